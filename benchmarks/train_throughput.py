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

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

RESULTS = Path(__file__).resolve().parent / "results"
ENV_ID = "latent_gym/FrankaLiftCube-v0"


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", help="recording to read (default: collect --episodes of FrankaLiftCube-v0)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--steps", type=int, default=40, help="timed steps per round")
    parser.add_argument("--warmup", type=int, default=5, help="untimed steps before each round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--num-workers", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a shared CPU)")
    parser.add_argument("--work-dir", default=os.path.join(tempfile.gettempdir(), "latent_gym_throughput"))
    parser.add_argument("--name", default="train_throughput", help="result file stem under benchmarks/results/")
    return parser.parse_args(argv)


def recording(args) -> str:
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


def lam_config(args):
    from latent_gym.lam import LAMConfig

    return LAMConfig(paradigm="lapo", regularizer="vae", reg_weight=1e-7, latent_dim=32, image_size=args.image_size)


def pipeline_round(args, data: str, round_index: int) -> float:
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
        lam_config(args),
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


def bare_round(args, frames: dict) -> float:
    """Samples/s of a plain loop: same model and optimizer, batches sliced from memory."""
    from latent_gym.lam import build

    torch.manual_seed(0)
    model = build(lam_config(args))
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


def main(argv=None) -> int:
    args = parse_args(argv)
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
        "command": " ".join(["train_throughput.py", *(argv if argv is not None else sys.argv[1:])]),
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
    sys.exit(main())
