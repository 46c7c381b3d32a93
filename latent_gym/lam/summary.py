"""Sizes and CPU speed of the model zoo: ``python -m latent_gym.lam.summary [--image-size 64]``.

Prints, per paradigm (default VAE regularizer, d_z=32), the trainable parameters and the
training (forward + backward + AdamW) and encode throughput on random frames.
"""

from __future__ import annotations

import argparse
import time

import torch

from latent_gym.lam.config import LAMConfig
from latent_gym.lam.model import build
from latent_gym.lam.registries import BACKBONES, PARADIGMS


def trainable_parameters(model: torch.nn.Module) -> int:
    return sum(parameter.numel() for parameter in model.parameters() if parameter.requires_grad)


def measure(config: LAMConfig, batch_size: int, steps: int) -> dict[str, float]:
    """Trainable parameters, train samples/s and encode pairs/s of one configuration."""
    model = build(config)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    obs = torch.rand(batch_size, 3, config.image_size, config.image_size)
    next_obs = (obs + 0.05 * torch.randn_like(obs)).clamp(0, 1)
    timings = []
    for _ in range(steps + 1):  # the first step warms up allocators and is not timed
        start = time.perf_counter()
        loss, _ = model.compute_loss(obs, next_obs)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        timings.append(time.perf_counter() - start)
    start = time.perf_counter()
    model.encode(obs, next_obs)
    encode_seconds = time.perf_counter() - start
    return {
        "parameters": trainable_parameters(model),
        "train_samples_per_s": batch_size * steps / sum(timings[1:]),
        "encode_pairs_per_s": batch_size / encode_seconds,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--backbone", default="conv", choices=BACKBONES.names())
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"image {args.image_size}px, batch {args.batch_size}, {args.threads} threads, backbone {args.backbone}")
    print(f"{'paradigm':10s} {'params':>10s} {'train samples/s':>16s} {'encode pairs/s':>15s}")
    for paradigm in PARADIGMS.names():
        config = LAMConfig(paradigm=paradigm, image_size=args.image_size, backbone=args.backbone)
        figures = measure(config, args.batch_size, args.steps)
        print(
            f"{paradigm:10s} {figures['parameters']:>10,d} {figures['train_samples_per_s']:>16.1f} "
            f"{figures['encode_pairs_per_s']:>15.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
