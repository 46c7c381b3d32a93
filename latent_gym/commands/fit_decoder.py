"""``latent-gym fit-decoder``: fit a latent-to-physical action decoder on a dataset's IDM latents.

Every (o_t, o_t+1) pair of the dataset is encoded with the LAM's IDM; a linear or MLP decoder
(optionally reading o_t) learns a_t from z_t on the training episodes, and its physical-action
MSE on held-out episodes is printed and stored in the decoder's JSON.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from latent_gym.decoders.config import DECODER_KINDS, DecoderConfig, FitConfig


def _hidden_sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"hidden sizes must be comma-separated integers, got {text!r}") from None
    return sizes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    defaults = FitConfig()
    parser.add_argument("--lam", required=True, help="LAM checkpoint directory (latent-gym train-lam --out)")
    parser.add_argument("--data", required=True, help="dataset path (latent-gym collect --out)")
    parser.add_argument("--out", required=True, help="decoder checkpoint FILE.safetensors (FILE.json is written beside it)")
    parser.add_argument("--kind", choices=DECODER_KINDS, default="mlp", help="decoder architecture (default: mlp)")
    parser.add_argument("--hidden-sizes", type=_hidden_sizes, default=(256, 256), help="MLP widths, e.g. 256,256")
    parser.add_argument("--condition-on-obs", action="store_true", help="also read o_t through a small conv encoder")
    parser.add_argument("--obs-image-size", type=int, default=64, help="side o_t is resized to for the conv encoder")
    parser.add_argument("--steps", type=int, default=defaults.steps, help="optimizer steps")
    parser.add_argument("--lr", type=float, default=defaults.lr, help="learning rate")
    parser.add_argument("--batch-size", type=int, default=defaults.batch_size, help="pairs per step")
    parser.add_argument("--weight-decay", type=float, default=defaults.weight_decay, help="AdamW weight decay")
    parser.add_argument("--early-stopping-fraction", type=float, default=defaults.early_stopping_fraction,
                        help="fraction of training episodes set aside to pick the best step (0: keep the last)")
    parser.add_argument("--seed", type=int, default=defaults.seed, help="seed of init, batches and the episode split")
    parser.add_argument("--val-fraction", type=float, default=defaults.val_fraction, help="fraction of episodes held out")
    parser.add_argument("--range-quantile", type=float, default=defaults.range_quantile,
                        help="latent range for the unit box: [q, 1-q] quantiles of training latents (0 = min/max)")
    parser.add_argument("--encode-batch-size", type=int, default=256, help="frame pairs per lam.encode call")
    parser.add_argument("--num-threads", type=int, default=0,
                        help="torch threads (0 keeps torch's default; 1 is often fastest on a busy shared CPU)")
    parser.add_argument("--env", default=None, help="optional env id whose action size the decoder must match")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")


def format_report(report: dict[str, Any]) -> str:
    """Markdown table of the decoder's physical-action MSE (held out and train, per dim)."""
    rows = ["| split | pairs | MSE | MSE per action dim |", "| --- | --- | --- | --- |"]
    for split in ("val", "train"):
        errors = report.get(split)
        if errors:
            per_dim = ", ".join(f"{value:.4g}" for value in errors["mse_per_dim"])
            rows.append(f"| {split} | {errors['pairs']} | {errors['mse']:.4g} | {per_dim} |")
    if report.get("val_mean_action_mse") is not None:
        rows.append(f"| val, mean-action baseline | {report['val']['pairs']} | {report['val_mean_action_mse']:.4g} | |")
    return "\n".join(rows)


def _env_action_shape(env_id: str) -> tuple[int, ...]:
    import gymnasium as gym

    import latent_gym  # noqa: F401  (registers the latent_gym ids)

    env = gym.make(env_id)
    try:
        return tuple(env.action_space.shape)
    finally:
        env.close()


def run(args: argparse.Namespace) -> int:
    from latent_gym.atomic_files import check_writable
    from latent_gym.decoders.checkpoint import save_decoder
    from latent_gym.decoders.fitting import fit_decoder_on_dataset

    for flag, path in (("--lam", args.lam), ("--data", args.data)):
        if not Path(path).exists():
            raise FileNotFoundError(f"{flag} {path!r} does not exist")
    check_writable(args.out, "--out")
    if args.num_threads > 0:
        import torch

        torch.set_num_threads(args.num_threads)
    fit = FitConfig(
        steps=args.steps, lr=args.lr, batch_size=args.batch_size, seed=args.seed, weight_decay=args.weight_decay,
        early_stopping_fraction=args.early_stopping_fraction, val_fraction=args.val_fraction,
        range_quantile=args.range_quantile,
    )  # fmt: skip
    decoder, report = fit_decoder_on_dataset(
        args.lam, args.data, kind=args.kind, hidden_sizes=args.hidden_sizes, condition_on_obs=args.condition_on_obs,
        obs_image_size=args.obs_image_size, fit=fit, encode_batch_size=args.encode_batch_size,
        progress=not args.no_progress, env_action_shape=_env_action_shape(args.env) if args.env else None,
    )  # fmt: skip
    weights_path = save_decoder(decoder, args.out, report)
    print(f"physical-action error of the {args.kind} decoder (d_z={decoder.latent_dim} -> d_a={decoder.action_dim}):")
    print(format_report(report))
    print(f"decoder written to {weights_path} (+ {weights_path.with_suffix('.json').name})")
    return 0
