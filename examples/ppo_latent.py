"""PPO (stable-baselines3) in a Franka task's physical or latent action space: one flag apart.

    python examples/ppo_latent.py --space physical --total-timesteps 300000
    python examples/ppo_latent.py --space latent --lam runs/lam --decoder runs/decoder
    python examples/ppo_latent.py --space latent-bc --lam runs/lam --decoder runs/decoder

``--space physical`` acts on the 7-D end-effector actions; ``latent`` on the unit box of a LAM's
latent space, decoded by a frozen decoder (one batched call for all sub-envs); ``latent-bc``
first behaviour-clones the actor on expert states labelled by the LAM's IDM, then fine-tunes it
with PPO (LAPO's Stage 3). Everything else is shared: state observations (proprioception and the
task's objects, nothing rendered), 4 sub-envs, VecNormalize, the hyper-parameters of
``latent_gym.rl.PPOConfig`` (``--ppo.n-steps``, ...). Without --lam/--decoder the latent spaces
first build a tiny LAM and decoder under --out/pipeline.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import torch

import latent_gym  # noqa: F401  (registers latent_gym/ and latent_gym/Latent- ids)
from latent_gym.cli import parse_script_args
from latent_gym.config_checks import check_choice
from latent_gym.pipeline import PipelineConfig
from latent_gym.rl import (
    FLAGS,
    TINY_PIPELINE,
    BCConfig,
    PPOConfig,
    check_space,
    latent_space_dirs,
    save_training_report,
    train_ppo,
)
from latent_gym.stops import run_until_stopped
from latent_gym.tracking import TRACKERS


@dataclass
class Args:
    """PPO in the physical or a latent action space of a latent_gym task (state observations)."""

    space: str = "physical"
    """'physical', 'latent' or 'latent-bc' (behaviour-cloned start in the latent space)."""
    env_id: str = "latent_gym/FrankaLiftCube-v0"
    """The physical task."""
    lam: str | None = None
    """LAM checkpoint directory (latent spaces); with --lam or --decoder unset, a tiny pipeline is built under --out."""
    decoder: str | None = None
    """Decoder checkpoint directory (latent-gym fit-decoder --out); must not read frames."""
    total_timesteps: int = 1_000_000
    """Env steps to train for (all sub-envs together)."""
    eval_every: int = 100_000
    """Env steps between deterministic evaluations on the fixed seeds."""
    eval_episodes: int = 30
    """Episodes of each evaluation."""
    seed: int = 0
    """Seed of the envs, the agent and the tiny pipeline."""
    out: str = "runs/ppo_latent"
    """Output folder: training_curve.png, results.json, ppo_agent.zip, vecnormalize.pkl (and pipeline/)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyper-parameters and the envs' shape."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning of --space latent-bc."""
    pipeline: PipelineConfig = field(default_factory=lambda: TINY_PIPELINE)
    """The tiny pipeline built when a latent space has no --lam/--decoder."""
    threads: int = 1
    """torch threads (1 is fastest for small models on a shared CPU)."""
    log: str = "none"
    """Also log the evaluation success and SB3's values to ``tensorboard`` (OUT/tensorboard) or an offline ``wandb`` run (OUT/wandb)."""

    def __post_init__(self) -> None:
        check_space(self.space)
        check_choice("log", self.log, TRACKERS)


def main(args: Args) -> float:
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    # 1. The latent space (LAM + decoder), built by the tiny pipeline when not given.
    lam = decoder = None
    if args.space != "physical":
        from latent_gym.decoders import load_decoder
        from latent_gym.lam import load

        lam_dir, decoder_dir = latent_space_dirs(args.lam, args.decoder, args.pipeline, args.env_id, args.seed, out)
        lam, decoder = load(lam_dir), load_decoder(decoder_dir)
    # 2. PPO in that space, evaluated on the fixed seeds every --eval-every steps.
    model, vec_normalize, curve, bc_info = train_ppo(args.env_id, args.space, args.total_timesteps, args.seed, args.ppo,
                                                     lam, decoder, args.bc, args.eval_every, args.eval_episodes,
                                                     tracking=args.log, tracking_dir=out)  # fmt: skip
    model.save(out / "ppo_agent")
    vec_normalize.save(str(out / "vecnormalize.pkl"))
    # 3. The curve PNG and results.json.
    final = curve.rates[-1]
    steps_per_s = model.num_timesteps / max(curve.train_seconds, 1e-9)
    png = save_training_report(list(zip(curve.steps, curve.rates)), final, out, f"PPO ({args.space}) on {args.env_id}",
                               label="deterministic eval on the fixed seeds", extra={"args": json.loads(json.dumps(dataclasses.asdict(args), default=str)), "eval_curve": curve.as_dict(),
                                "bc": bc_info, "train_steps_per_s": steps_per_s})  # fmt: skip
    print(f"final success rate over {args.eval_episodes} episodes: {final:.2f}; {steps_per_s:.0f} env steps/s; curve: {png}")
    return final


if __name__ == "__main__":
    args = parse_script_args(Args, flags=FLAGS)
    raise SystemExit(run_until_stopped(Path(__file__).name, lambda: main(args)))
