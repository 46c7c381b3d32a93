"""`latent-gym train-lam`: train a latent action model on a frame-pair dataset.

Runs alone or under `torchrun --nproc_per_node=N -m latent_gym.cli train-lam ...` (DDP) with no
change. Every flag defaults to "not given": a fresh run fills in the TrainConfig/LAMConfig
defaults, a resumed run (--resume) the values saved in its checkpoint.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys

# Flags named like their LAMConfig field (dashes for underscores). TrainConfig flags are
# likewise named like their field; build_configs reads them off dataclasses.fields(TrainConfig).
_LAM_FIELDS = ("paradigm", "regularizer", "reg_weight", "latent_dim", "image_size", "backbone")


def _offsets(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"offsets must be comma-separated integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"offsets must list at least one integer, got {text!r}")
    return values


def _key_value(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--lam-set takes KEY=VALUE, got {text!r}")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw  # plain strings need no quotes: delta=dino
    return key.strip(), value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from latent_gym.lam.config import BACKBONES, PARADIGMS, REGULARIZERS
    from latent_gym.training.config import LR_SCHEDULES

    data = parser.add_argument_group("data and output")
    data.add_argument("--data", help="Minari frame-pair dataset folder (from `latent-gym collect`)")
    data.add_argument("--out", required=True, help="output folder: checkpoint, metrics.jsonl, training_curve.png")
    data.add_argument("--offsets", type=_offsets, help="frame offsets k of training pairs (default 1,2,3,4,5)")
    data.add_argument("--val-offsets", type=_offsets, help="frame offsets of validation pairs (default 1)")
    data.add_argument("--val-fraction", type=float, help="fraction of episodes held out (default 0.1)")

    model = parser.add_argument_group("model (LAMConfig)")
    model.add_argument("--paradigm", choices=PARADIGMS, help="default lapo")
    model.add_argument("--regularizer", choices=REGULARIZERS, help="default vae")
    model.add_argument("--reg-weight", type=float, help="lambda_reg (default: the paper's value per regularizer)")
    model.add_argument("--latent-dim", type=int, help="d_z (default 32)")
    model.add_argument("--image-size", type=int, help="model image side; frames are resized (default: the dataset's)")
    model.add_argument("--backbone", choices=BACKBONES, help="default conv")
    model.add_argument("--lam-set", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
                       help="any other LAMConfig field, e.g. --lam-set delta=flow --lam-set vq_codebook_size=128")

    optim = parser.add_argument_group("optimization (TrainConfig)")
    optim.add_argument("--steps", type=int, help="optimizer steps (default 1000)")
    optim.add_argument("--batch-size", type=int, help="global batch size (default 64)")
    optim.add_argument("--lr", type=float, help="AdamW learning rate (default 3e-4)")
    optim.add_argument("--weight-decay", type=float, help="AdamW weight decay (default 1e-2)")
    optim.add_argument("--warmup-steps", type=int, help="linear warmup steps (default 0)")
    optim.add_argument("--lr-schedule", choices=LR_SCHEDULES, help="default constant")
    optim.add_argument("--grad-clip", type=float, help="gradient-norm clip, 0 off (default 1.0)")
    optim.add_argument("--seed", type=int, help="seed of init, data order, split and noise (default 0)")

    run = parser.add_argument_group("run control")
    run.add_argument("--val-every", type=int, help="validate every N steps, 0 only at the end (default 500)")
    run.add_argument("--val-samples", type=int, help="held-out pairs per validation (default 512)")
    run.add_argument("--save-every", type=int, help="checkpoint every N steps, 0 only at the end (default 1000)")
    run.add_argument("--log-every", type=int, help="metrics.jsonl record every N steps (default 10)")
    run.add_argument("--max-minutes", type=float, help="stop with a checkpoint after N minutes (default: no limit)")
    run.add_argument("--resume", action="store_true", help="continue the checkpoint in --out")
    run.add_argument("--num-workers", type=int, help="DataLoader workers per process (default 0)")
    run.add_argument("--num-threads", type=int, help="torch threads per process, 0 torch's default (default 0)")
    run.add_argument("--device", help="auto, cpu, cuda or cuda:N (default auto)")
    run.add_argument("--find-unused-parameters", action="store_true", default=None,
                     help="DDP find_unused_parameters, for losses that skip some parameters")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")


def _given(args, fields: tuple[str, ...]) -> dict:
    return {name: getattr(args, name) for name in fields if getattr(args, name, None) is not None}


def build_configs(args) -> tuple:
    """(TrainConfig, LAMConfig-or-dict) from the flags, over the saved run when resuming."""
    from latent_gym.lam import LAMConfig
    from latent_gym.training import TrainConfig
    from latent_gym.training.checkpointing import read_state_json

    # Fields without a flag (betas, min_lr_ratio, progress, extra) are absent from args and
    # skipped; resume, progress and extra are set from the flags below in any case.
    train_values = _given(args, tuple(f.name for f in dataclasses.fields(TrainConfig)))
    lam_values = _given(args, _LAM_FIELDS)
    lam_values.update(dict(args.lam_set))
    if args.resume:
        # Only the saved configs are needed here: Trainer checks the files' integrity on resume.
        state = read_state_json(args.out)
        base_train = dict(state["train_config"])
        base_lam = dict(state.get("lam_config") or {})
    else:
        base_train, base_lam = {}, {}
        lam_values.setdefault("seed", train_values.get("seed", 0))
    train_values = {**base_train, **train_values, "resume": bool(args.resume),
                    "progress": not args.no_progress,
                    "extra": {"argv": sys.argv[1:]}}
    train_config = TrainConfig.from_dict(train_values)
    lam_values = {**base_lam, **lam_values}
    # Without --image-size the trainer takes the dataset's size, so keep a dict until then.
    lam_config = LAMConfig.from_dict(lam_values) if "image_size" in lam_values else lam_values
    return train_config, lam_config


def run(args) -> int:
    from latent_gym.training import train

    is_main = int(os.environ.get("RANK", "0")) == 0
    train_config, lam_config = build_configs(args)
    if not train_config.data:
        raise ValueError("--data is required (the dataset folder to train on)")
    result = train(train_config, lam_config)
    if is_main:
        print(f"stopped at step {result.step} ({result.stop_reason}); checkpoint in {result.out}")
        for name, value in result.final_validation.items():
            print(f"  val {name}: {value:.4g}" if isinstance(value, float) else f"  val {name}: {value}")
    if result.stop_reason.startswith("signal:"):
        name = result.stop_reason.split(":", 1)[1]
        return 128 + int(getattr(signal, name, signal.SIGTERM))
    return 0
