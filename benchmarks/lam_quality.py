"""LAM quality benchmark: LAPO + VAE(1e-7), d_z=32 on noisy-expert FrankaLiftCube-v0 episodes.

1. collects ``--episodes`` noisy-expert episodes (reused when the recording already exists),
2. trains the model on the CPU for at most ``--minutes`` (time-budgeted; rerunning resumes),
3. scores held-out episodes with the paper's proxy metrics (SSIM gain, MSE gain on (o_t, o_t+1),
   pooled, with the per-pair mean and median; linear and MLP probe losses) for the trained model
   and the same model with untrained weights,
4. prints a Markdown table and writes it with a JSON twin under benchmarks/results/.

Targets: pooled SSIM gain >= 0.3, pooled MSE gain >= 0.5, probes clearly below the untrained ones.

    python benchmarks/lam_quality.py                                   # the full 20-minute run
    python benchmarks/lam_quality.py --episodes 30 --minutes 3 --image-size 64   # a quick one
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from latent_gym.config_checks import check_int, check_number
from latent_gym.provenance import command_line

RESULTS = Path(__file__).resolve().parent / "results"
ENV_ID = "latent_gym/FrankaLiftCube-v0"
TARGETS = {"ssim_gain": 0.3, "mse_gain": 0.5}
LONG_PROBE_STEPS = 2000
BATCH = 256  # frame pairs per encode/predict call when scoring


@dataclass
class Args:
    """LAM quality benchmark: LAPO + VAE(1e-7), d_z=32 on noisy-expert FrankaLiftCube-v0 episodes."""

    episodes: int = 100
    """Noisy-expert episodes to collect."""
    noise: float = 0.1
    """Expert action noise (std)."""
    minutes: float = 20.0
    """Training time budget (a resumed run gets a fresh one)."""
    image_size: int = 64
    """Frame side in pixels."""
    batch_size: int = 32
    """Frame pairs per training step."""
    lr: float = 1e-3
    """AdamW learning rate."""
    latent_dim: int = 32
    """d_z of the model."""
    threads: int = 0
    """torch threads, 0 torch's default."""
    work_dir: str = os.path.join(os.environ.get("TMPDIR", "/tmp"), "latent_gym_lam_quality")
    """Where the recording and checkpoint go (reused by later runs)."""
    fresh: bool = False
    """Retrain from scratch instead of resuming."""
    name: str = "lam_quality"
    """Result file stem under benchmarks/results/."""
    seed: int = 0
    """Seed of the collection, the model and the probes."""

    def __post_init__(self) -> None:
        check_int("episodes", self.episodes)
        check_number("noise", self.noise, 0.0)
        if not self.minutes > 0:
            raise ValueError(f"minutes must be > 0, got {self.minutes!r}")
        check_int("batch_size", self.batch_size)
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        check_int("threads", self.threads, 0)
        if not self.name or "/" in self.name:
            raise ValueError(f"name must be a file stem (no '/'), got {self.name!r}")
        self.lam_config()  # checks image_size and latent_dim

    def lam_config(self):
        """The benchmarked model: LAPO + VAE(1e-7) at --latent-dim and --image-size."""
        from latent_gym.lam import LAMConfig

        return LAMConfig(
            paradigm="lapo",
            regularizer="vae",
            reg_weight=1e-7,
            latent_dim=self.latent_dim,
            image_size=self.image_size,
            seed=self.seed,
        )


def collect_episodes(args: Args, data_dir: Path) -> None:
    from latent_gym.data import CollectConfig, collect

    config = CollectConfig(
        env_id=ENV_ID,
        out=str(data_dir),
        episodes=args.episodes,
        policy="expert",
        noise=args.noise,
        seed=args.seed,
        image_size=args.image_size,
        resume=True,
    )
    started = time.perf_counter()
    result = collect(config)
    print(f"collect: {result.total} episodes in {data_dir} ({result.recorded} new, {time.perf_counter() - started:.0f} s)")


def train_model(args: Args, data_dir: Path, run_dir: Path):
    import shutil

    from latent_gym.training import TrainConfig, train
    from latent_gym.training.trainer_state import has_checkpoint

    if args.fresh:
        shutil.rmtree(run_dir, ignore_errors=True)
    lam_config = args.lam_config()
    resume = has_checkpoint(run_dir)
    # steps is a ceiling: the time budget ends the run. A resumed run gets a fresh budget.
    config = TrainConfig(
        data=str(data_dir),
        out=str(run_dir),
        steps=1_000_000,
        batch_size=args.batch_size,
        lr=args.lr,
        val_every=250,
        save_every=250,
        log_every=25,
        seed=args.seed,
        max_minutes=args.minutes,
        num_threads=args.threads,
        resume=resume,
    )
    started = time.perf_counter()
    result = train(config, lam_config)
    print(f"train: step {result.step} ({result.stop_reason}) in {(time.perf_counter() - started) / 60:.1f} min")
    return lam_config, result


def proxy_metrics(model, train_pairs, val_pairs, seed: int) -> dict:
    """SSIM/MSE gain on held-out (o_t, o_t+1) and probe losses (train z -> held-out z)."""
    from latent_gym.metrics import fit_probe, gain_aggregates, lam_components
    from latent_gym.scoring import score_transitions

    scored_val = score_transitions(model, val_pairs.obs, val_pairs.next_obs, batch_size=BATCH)
    z_val = scored_val.latents
    z_train = score_transitions(model, train_pairs.obs, train_pairs.next_obs, predict=False, batch_size=BATCH).latents
    gains = gain_aggregates(scored_val.gains)
    scored, excluded = gains.pop("scored"), gains.pop("excluded")
    probes = {}
    for kind in ("linear", "mlp"):
        # The paper's 50-step protocol, plus a long fit: 50 steps at lr 1e-3 leave a linear
        # probe near its random init, so the long fit shows how much action the latents keep.
        for suffix, steps in (("", 50), ("_long", LONG_PROBE_STEPS)):
            probes[f"{kind}_probe{suffix}"] = fit_probe(
                z_train, train_pairs.actions, z_val, val_pairs.actions, kind=kind, seed=seed, steps=steps
            )
    return {**gains, **probes, "scored_pairs": scored, "excluded_pairs": excluded, "components": lam_components(model)}


def markdown(report: dict) -> str:
    trained, untrained = report["trained"], report["untrained"]
    from latent_gym.lam.config import describe_components

    rows = [
        ("SSIM gain, pooled (higher is better, target >= 0.3)", "ssim_gain"),
        ("SSIM gain, per-pair mean", "ssim_gain_mean"),
        ("SSIM gain, per-pair median", "ssim_gain_median"),
        ("MSE gain, pooled (higher is better, target >= 0.5)", "mse_gain"),
        ("MSE gain, per-pair mean", "mse_gain_mean"),
        ("MSE gain, per-pair median", "mse_gain_median"),
        ("Linear probe MSE (lower is better)", "linear_probe"),
        ("MLP probe MSE (lower is better)", "mlp_probe"),
        (f"Linear probe MSE, {LONG_PROBE_STEPS} steps (supplementary)", "linear_probe_long"),
        (f"MLP probe MSE, {LONG_PROBE_STEPS} steps (supplementary)", "mlp_probe_long"),
    ]
    lines = [
        f"LAPO + VAE(1e-7), d_z={report['latent_dim']}, {report['image_size']}x{report['image_size']}, "
        f"{report['episodes']} noisy-expert episodes of {ENV_ID} (noise {report['noise']}); "
        f"{report['train_steps']} steps in {report['train_minutes']:.1f} min on {report['device']}; "
        f"held-out: {trained['scored_pairs']} pairs of {report['val_episodes']} episodes "
        f"({trained['excluded_pairs']} with o_t == o_t+1 excluded). Pooled gain: summed numerators over summed "
        f"denominators of the paper's formula (robust to near-static pairs). Frozen components: "
        f"{describe_components(trained['components'])}.",
        "",
        "| metric | trained | untrained |",
        "|---|---|---|",
    ]
    lines += [f"| {label} | {trained[key]:.4f} | {untrained[key]:.4f} |" for label, key in rows]
    lines += ["", f"Predicting the mean training action gives a held-out MSE of {report['mean_action_mse']:.4f}."]
    return "\n".join(lines) + "\n"


def main(args: Args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from latent_gym.data import FramePairDataset, load_transitions
    from latent_gym.lam import build, load

    work = Path(args.work_dir)
    data_dir = work / f"franka_lift_{args.episodes}ep_{args.image_size}px_noise{args.noise:g}_seed{args.seed}"
    run_dir = work / f"lapo_vae_dz{args.latent_dim}_{data_dir.name}"
    collect_episodes(args, data_dir)
    started = time.perf_counter()
    lam_config, result = train_model(args, data_dir, run_dir)
    # All sessions of a resumed run count toward the budget: take the trainer's own clock.
    train_minutes = (
        json.loads((run_dir / "trainer_state.json").read_text()).get("train_seconds", time.perf_counter() - started) / 60
    )

    if args.threads:
        torch.set_num_threads(args.threads)
    train_pairs = load_transitions(data_dir, split="train", seed=args.seed)
    val_split = FramePairDataset(data_dir, offsets=(1,), split="val", seed=args.seed)  # what load_transitions builds
    val_pairs = val_split.transitions()
    torch.manual_seed(args.seed)
    mean_action_mse = float(((val_pairs.actions - train_pairs.actions.mean(axis=0)) ** 2).mean())
    report = {
        "mean_action_mse": mean_action_mse,
        "episodes": args.episodes,
        "noise": args.noise,
        "image_size": args.image_size,
        "latent_dim": args.latent_dim,
        "train_steps": result.step,
        "train_minutes": train_minutes,
        "stop_reason": result.stop_reason,
        "batch_size": args.batch_size,
        "lr": args.lr,
        "val_episodes": val_split.num_episodes,
        "device": f"CPU ({platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{torch.get_num_threads()} torch threads)",
        "command": command_line(),
        "trained": proxy_metrics(load(run_dir), train_pairs, val_pairs, args.seed),
        "untrained": proxy_metrics(build(lam_config).eval(), train_pairs, val_pairs, args.seed),
    }
    report["targets_met"] = {
        "ssim_gain": report["trained"]["ssim_gain"] >= TARGETS["ssim_gain"],
        "mse_gain": report["trained"]["mse_gain"] >= TARGETS["mse_gain"],
        "probes_better_than_untrained": all(report["trained"][k] < report["untrained"][k] for k in ("linear_probe", "mlp_probe")),
    }
    table = markdown(report)
    print(table)
    print("targets met:", report["targets_met"])
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{args.name}.md").write_text(table)
    (RESULTS / f"{args.name}.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {RESULTS / (args.name + '.md')} and .json")
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("lam_quality.py", lambda: main(parsed)))
