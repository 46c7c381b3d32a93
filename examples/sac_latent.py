"""SAC (stable-baselines3) acting in the latent action space of a Franka task.

Same pipeline as examples/ppo_latent.py with an off-policy agent: latent actions in
[-1, 1]^d_z are decoded into 7-DoF end-effector actions by LatentActionSpace. Without
--lam/--decoder, a tiny LAM and decoder are built first from a few expert episodes.

    python examples/sac_latent.py --total-timesteps 20000 --obs-type state
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import latent_gym  # noqa: F401  (registers latent_gym/ and latent_gym/Latent- ids)
from latent_gym.cli import parse_script_args
from latent_gym.rl import FLAGS, LatentRLArgs, SuccessRateCallback, finish_training, latent_env_kwargs
from latent_gym.stops import run_until_stopped


@dataclass
class Args(LatentRLArgs):
    """SAC in a LAM's latent action space (shared flags: latent_gym.rl.LatentRLArgs)."""

    out: str = "runs/sac_latent"
    """Output folder: training_curve.png, results.json, sac_agent.zip and the tiny pipeline."""
    buffer_size: int = 100_000
    """Replay buffer capacity (transitions); pixel observations need a smaller one."""
    learning_starts: int = 500
    """Random-action steps before the first gradient step."""
    batch_size: int = 256
    """Minibatch size of each gradient step."""
    learning_rate: float = 3e-4
    """Adam learning rate of actor, critics and entropy coefficient."""


def main(args: Args) -> float:
    torch.set_num_threads(args.threads)
    # 1. The latent-action env: gym.make("latent_gym/Latent-<Task>", lam=..., decoder=...).
    env_id, env_kwargs = latent_env_kwargs(args)
    envs = make_vec_env(env_id, n_envs=args.num_envs, seed=args.seed, env_kwargs=env_kwargs)
    # 2. SAC squashes its actions into [-1, 1]: exactly the latent box LatentActionSpace rescales.
    model = SAC(args.policy, envs, buffer_size=args.buffer_size, learning_starts=args.learning_starts,
                batch_size=args.batch_size, learning_rate=args.learning_rate, seed=args.seed, device="cpu", verbose=1)  # fmt: skip
    model.set_logger(configure(args.out, ["stdout", "csv"]))  # progress.csv beside the curve
    success = SuccessRateCallback()
    model.learn(total_timesteps=args.total_timesteps, callback=success)
    envs.close()
    # 3. Deterministic evaluation, training curve PNG and results.json.
    return finish_training(model, success, args, env_id, env_kwargs, "SAC")


if __name__ == "__main__":
    args = parse_script_args(Args, flags=FLAGS)
    raise SystemExit(run_until_stopped(Path(__file__).name, lambda: main(args)))
