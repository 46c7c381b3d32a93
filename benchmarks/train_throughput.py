"""Training throughput: the real pipeline against a bare PyTorch loop with the same model.

Pipeline: FramePairDataset (a FrankaLiftCube-v0 recording) -> DataLoader with the trainer's
resumable sampler -> latent_gym.training's step (device transfer, compute_loss through the
objective module, AdamW, gradient clipping, loss bookkeeping), timed from the trainer's own
samples/s records. Bare loop: the same model, optimizer and batch size over pre-collated
in-memory uint8 tensors. Rounds alternate between the two so load from other processes hits
both alike; the medians and the pipeline's overhead are printed (target: at most 15%).

    python benchmarks/train_throughput.py --image-size 64 --batch-size 32 --rounds 3
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from latent_gym.config_checks import check_int
from latent_gym.provenance import command_line

RESULTS = Path(__file__).resolve().parent / "results"
ENV_ID = "latent_gym/FrankaLiftCube-v0"


@dataclass
class Args:
    """Training throughput: the real pipeline against a bare PyTorch loop with the same model."""

    data: str | None = None
    """Recording to read (None: collect --episodes of FrankaLiftCube-v0 under --work-dir)."""
    episodes: int = 20
    """Episodes to collect when --data is not given."""
    image_size: int = 64
    """Frame side in pixels (of the collected recording and the model)."""
    batch_size: int = 32
    """Frame pairs per training step."""
    steps: int = 40
    """Timed steps per round."""
    warmup: int = 5
    """Untimed steps before each round (also the trainer's logging interval)."""
    rounds: int = 3
    """Alternating rounds of the pipeline and the bare loop; medians are reported."""
    num_workers: int = 0
    """DataLoader worker processes of the pipeline."""
    threads: int = 1
    """torch threads (1 is fastest on a shared CPU)."""
    work_dir: str = os.path.join(tempfile.gettempdir(), "latent_gym_throughput")
    """Where the collected recording and the pipeline's runs go."""
    name: str = "train_throughput"
    """Result file stem under benchmarks/results/."""

    def __post_init__(self) -> None:
        for field_name in ("episodes", "batch_size", "steps", "warmup", "rounds", "threads"):
            check_int(field_name, getattr(self, field_name))
        check_int("num_workers", self.num_workers, 0)
        if not self.name or "/" in self.name:
            raise ValueError(f"name must be a file stem (no '/'), got {self.name!r}")
        self.lam_config()  # checks image_size

    def lam_config(self):
        """The timed model: LAPO + VAE(1e-7), d_z=32 at --image-size."""
        from latent_gym.lam import LAMConfig

        return LAMConfig(paradigm="lapo", regularizer="vae", reg_weight=1e-7, latent_dim=32, image_size=self.image_size)


def recording(args: Args) -> str:
    if args.data:
        return args.data
    from latent_gym.data import CollectConfig, collect

    out = Path(args.work_dir) / f"franka_lift_{args.episodes}ep_{args.image_size}px"
    collect(
        CollectConfig(
            env_id=ENV_ID,
            out=str(out),
            episodes=args.episodes,
            noise=0.1,
            image_size=args.image_size,
            resume=True,
            show_progress=False,
        )
    )
    return str(out)


def pipeline_round(args: Args, data: str, round_index: int) -> float:
    """Samples/s of the trainer over the timed steps (its own per-window measurements)."""
    from latent_gym.training import TrainConfig, train

    out = Path(args.work_dir) / f"run_{round_index}"
    if out.exists():
        import shutil

        shutil.rmtree(out)
    steps = args.warmup + args.steps
    result = train(
        TrainConfig(
            data=data,
            out=str(out),
            steps=steps,
            batch_size=args.batch_size,
            lr=1e-3,
            val_every=0,
            save_every=0,
            log_every=args.warmup,
            val_samples=args.batch_size,
            num_workers=args.num_workers,
            num_threads=args.threads,
            device="cpu",
            progress=False,
        ),
        args.lam_config(),
    )
    records = [r for r in result.history if r["split"] == "train"]
    # Each record covers the steps since the previous one; the first covers the warmup.
    timed = [
        (now["step"] - before["step"], now["samples_per_s"])
        for before, now in zip(records, records[1:])
        if before["step"] >= args.warmup
    ]
    seconds = sum(steps * args.batch_size / rate for steps, rate in timed)
    return sum(steps for steps, _ in timed) * args.batch_size / seconds


def bare_round(args: Args, frames: dict) -> float:
    """Samples/s of a plain loop: same model and optimizer, batches sliced from memory."""
    from latent_gym.lam import build

    torch.manual_seed(0)
    model = build(args.lam_config())
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-2)
    count = frames["obs"].shape[0]
    order = torch.randperm(count)

    def step(i: int) -> None:
        index = order[(i * args.batch_size + torch.arange(args.batch_size)) % count]
        loss, _ = model.compute_loss(frames["obs"][index], frames["next_obs"][index])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()

    for i in range(args.warmup):
        step(i)
    started = time.perf_counter()
    for i in range(args.warmup, args.warmup + args.steps):
        step(i)
    return args.steps * args.batch_size / (time.perf_counter() - started)


def main(args: Args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(args.threads)
    from latent_gym.data import FramePairDataset

    data = recording(args)
    dataset = FramePairDataset(data, split="train")
    sample = [dataset[i] for i in torch.randperm(len(dataset))[: 8 * args.batch_size].tolist()]
    frames = {key: torch.stack([item[key] for item in sample]) for key in ("obs", "next_obs")}
    pipeline, bare = [], []
    for round_index in range(args.rounds):
        pipeline.append(pipeline_round(args, data, round_index))
        bare.append(bare_round(args, frames))
        print(f"round {round_index + 1}: pipeline {pipeline[-1]:.1f} samples/s, bare {bare[-1]:.1f} samples/s")
    pipe_median, bare_median = statistics.median(pipeline), statistics.median(bare)
    overhead = 100.0 * (bare_median - pipe_median) / bare_median
    report = {
        "pipeline_samples_per_s": pipe_median,
        "bare_samples_per_s": bare_median,
        "overhead_percent": overhead,
        "rounds": {"pipeline": pipeline, "bare": bare},
        "image_size": args.image_size,
        "batch_size": args.batch_size,
        "steps": args.steps,
        "num_workers": args.num_workers,
        "threads": args.threads,
        "pairs": len(dataset),
        "command": command_line(),
    }
    print(
        f"LAPO+VAE d_z=32 {args.image_size}x{args.image_size}, batch {args.batch_size}, "
        f"{args.threads} thread(s), {args.num_workers} workers"
    )
    print(f"pipeline (FramePairDataset + DataLoader + trainer step): {pipe_median:.1f} samples/s")
    print(f"bare loop over in-memory tensors:                          {bare_median:.1f} samples/s")
    print(f"pipeline overhead: {overhead:.1f}% (target <= 15%)")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{args.name}.json").write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("train_throughput.py", lambda: main(parsed)))
