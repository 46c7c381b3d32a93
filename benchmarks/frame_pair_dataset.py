"""Cost of the frame-pair data pipeline against a bare in-memory training loop.

Writes a synthetic recording (or reads --data PATH), then times the same small conv model
trained (a) on batches sliced from in-memory tensors and (b) through FramePairDataset with a
shuffling DataLoader, and prints samples/s and the pipeline's overhead. Target: < 15%.

    python benchmarks/frame_pair_dataset.py --image-size 64 --steps 30
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader

from latent_gym.config_checks import check_int
from latent_gym.data import FramePairDataset, collate_frame_pairs
from latent_gym.data.minari_io import EpisodeInfo, write_episode


@dataclass
class Args:
    """Cost of the frame-pair data pipeline against a bare in-memory training loop."""

    data: str | None = None
    """Recording to read (None: a synthetic one of 20 episodes of 50 steps)."""
    image_size: int = 64
    """Frame side of the synthetic recording, in pixels (a multiple of 4: the model halves it twice)."""
    batch_size: int = 64
    """Frame pairs per training step."""
    steps: int = 30
    """Timed training steps of each loop (in rounds of 5)."""
    workers: int = 0
    """DataLoader worker processes (0: load in the main process)."""

    def __post_init__(self) -> None:
        check_int("image_size", self.image_size, 8)
        if self.image_size % 4:
            raise ValueError(f"image_size must be a multiple of 4, got {self.image_size!r}")
        check_int("batch_size", self.batch_size)
        check_int("steps", self.steps)
        check_int("workers", self.workers, 0)


def synthetic_recording(path: str, episodes: int, steps: int, image_size: int) -> None:
    rng = np.random.default_rng(0)
    for seed in range(episodes):
        pixels = rng.integers(0, 256, (steps + 1, image_size, image_size, 3), dtype=np.uint8)
        write_episode(
            path,
            pixels=pixels,
            actions=rng.uniform(-1, 1, (steps, 7)).astype(np.float32),
            rewards=np.zeros(steps),
            terminations=np.eye(steps, dtype=bool)[-1],
            truncations=np.zeros(steps, bool),
            is_success=np.zeros(steps + 1, bool),
            seed=seed,
            action_space=gym.spaces.Box(-1, 1, (7,), np.float32),
            info=EpisodeInfo("synthetic", "synthetic", "pixels", (image_size, image_size, 3), 7),
        )


def small_model() -> nn.Module:
    """About the size of the CPU LAMs: conv encoder of the pair, conv decoder of the next frame."""
    return nn.Sequential(
        nn.Conv2d(6, 32, 4, 2, 1),
        nn.ReLU(),
        nn.Conv2d(32, 64, 4, 2, 1),
        nn.ReLU(),
        nn.Conv2d(64, 64, 3, 1, 1),
        nn.ReLU(),
        nn.ConvTranspose2d(64, 32, 4, 2, 1),
        nn.ReLU(),
        nn.ConvTranspose2d(32, 3, 4, 2, 1),
    )


def train_step(model, optimizer, obs: torch.Tensor, next_obs: torch.Tensor) -> None:
    # uint8 (B, H, W, 3) -> float (B, 3, H, W) in [0, 1], as a LAM trainer would.
    x = obs.permute(0, 3, 1, 2).float() / 255
    y = next_obs.permute(0, 3, 1, 2).float() / 255
    loss = nn.functional.mse_loss(model(torch.cat([x, y], 1)), y)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()


def timed(fn, steps: int) -> float:
    start = time.perf_counter()
    fn(steps)
    return time.perf_counter() - start


def main(args: Args) -> None:
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.data or tmp
        if args.data is None:
            synthetic_recording(tmp, episodes=20, steps=50, image_size=args.image_size)
        start = time.perf_counter()
        dataset = FramePairDataset(path, split="all")
        load_s = time.perf_counter() - start
    print(
        f"loaded {dataset.num_episodes} episodes, {len(dataset.frames)} frames {dataset.image_shape} in {load_s:.2f} s; "
        f"{len(dataset)} pairs; torch threads {torch.get_num_threads()}"
    )

    model = small_model()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    frames = torch.from_numpy(dataset.frames.copy())
    starts = torch.from_numpy(dataset.pair_starts)
    offsets = torch.from_numpy(dataset.pair_offsets)
    generator = torch.Generator().manual_seed(0)

    def bare(steps: int) -> None:
        for _ in range(steps):
            pick = torch.randint(len(starts), (args.batch_size,), generator=generator)
            train_step(model, optimizer, frames[starts[pick]], frames[starts[pick] + offsets[pick]])

    loader = DataLoader(
        dataset,
        batch_size=args.batch_size,
        shuffle=True,
        num_workers=args.workers,
        drop_last=True,
        persistent_workers=args.workers > 0,
        collate_fn=collate_frame_pairs,
    )
    default_loader = DataLoader(dataset, batch_size=args.batch_size, shuffle=True, drop_last=True)

    def pipeline(steps: int) -> None:
        done = 0
        while done < steps:
            for batch in loader:
                train_step(model, optimizer, batch["obs"], batch["next_obs"])
                done += 1
                if done == steps:
                    return

    def loader_only(steps: int, which=loader) -> None:
        done = 0
        while done < steps:
            for _ in which:
                done += 1
                if done == steps:
                    return

    bare(2), pipeline(2)  # warm-up (workers, allocator)
    # Alternate short rounds so that load from other jobs hits both loops alike; compare medians.
    rounds, per_round = max(args.steps // 5, 1), min(5, args.steps)
    bare_times, pipeline_times = [], []
    for _ in range(rounds):
        bare_times.append(timed(bare, per_round))
        pipeline_times.append(timed(pipeline, per_round))
    bare_s, pipeline_s = float(np.median(bare_times)), float(np.median(pipeline_times))
    loading_s = timed(loader_only, per_round)
    default_s = timed(lambda steps: loader_only(steps, default_loader), per_round)
    samples = per_round * args.batch_size
    print(f"data loading alone:         {samples / loading_s:9.0f} samples/s (collate_frame_pairs)")
    print(f"  with default_collate:     {samples / default_s:9.0f} samples/s")
    print(f"bare in-memory training:    {samples / bare_s:9.0f} samples/s (median of {rounds} rounds)")
    print(f"FramePairDataset training:  {samples / pipeline_s:9.0f} samples/s (workers={args.workers})")
    # On a shared machine the training timings drift by more than the loader costs; the
    # loader's own time over the bare step time is the steadier estimate of the overhead.
    print(f"overhead, measured:         {100 * (pipeline_s / bare_s - 1):9.1f} %")
    print(f"overhead, loader time/step: {100 * loading_s / bare_s:9.1f} %")


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("frame_pair_dataset.py", lambda: main(parsed)))
