"""``latent-gym train-lam``: train a latent action model on a frame-pair dataset.

Runs alone or under `torchrun --nproc_per_node=N -m latent_gym.cli train-lam ...` (DDP) with no
change. Flags: the TrainConfig fields (``--data``, ``--out``, ``--steps``, ...) and the LAMConfig
fields under ``--lam.`` (``--lam.width 8``; the common ones also bare: ``--latent-dim 32``).
Without ``--lam.image-size`` the model reads frames at the dataset's size; with ``--resume`` the
saved run's settings are the defaults, so ``--out DIR --resume`` alone continues it.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from latent_gym.lam.config import LAMConfig
from latent_gym.training.config import TrainConfig


@dataclass(frozen=True)
class Config:
    """Train a latent action model (Stage I) on a recording from ``latent-gym collect``."""

    train: Annotated[TrainConfig, tyro.conf.OmitArgPrefixes]
    """How to train: dataset, output folder, optimization and run control."""
    lam: LAMConfig = field(default_factory=LAMConfig)
    """The model: paradigm, regularizer, d_z, backbone and their options."""


FLAGS = {
    TrainConfig: {"extra": tyro.conf.Suppress},  # filled with the command line below
    LAMConfig: {
        name: tyro.conf.arg(aliases=(f"--{name.replace('_', '-')}",))
        for name in ("paradigm", "regularizer", "reg_weight", "latent_dim", "image_size", "backbone")
    },
}


def parse(argv: Sequence[str], prog: str) -> Config:
    """Parse twice: the second time with the defaults of this run (the saved run's settings when
    resuming, else the dataset's image size and the training seed as the LAM's)."""
    from latent_gym.cli import parse as parse_flags

    first = parse_flags(Config, argv, prog, flags=FLAGS)
    config = parse_flags(Config, argv, prog, default=_run_defaults(first), flags=FLAGS)
    return dataclasses.replace(config, train=dataclasses.replace(config.train, extra={"argv": list(argv)}))


def _run_defaults(first: Config) -> Config:
    if first.train.resume:
        from latent_gym.training.trainer_state import read_state_json

        # Only the saved configs are needed here: Trainer checks the files' integrity on resume.
        state = read_state_json(first.train.out)
        saved = {**state["train_config"], "out": first.train.out, "resume": True, "progress": True, "extra": {}}
        lam = state.get("lam_config")
        return Config(TrainConfig.from_dict(saved), LAMConfig.from_dict(lam) if lam else first.lam)
    image_size = _dataset_image_size(first.train.data)
    lam = LAMConfig(seed=first.train.seed, **({"image_size": image_size} if image_size else {}))
    return Config(first.train, lam)


def _dataset_image_size(data: str) -> int | None:
    """Frame side of the recording at ``data``; None where there is none yet (train reports it)."""
    if not data or not Path(data).exists():
        return None
    from latent_gym.data.minari_io import episode_info, minari_dirs

    return int(episode_info(minari_dirs(data)[0]).image_shape[0])


def run(config: Config) -> int:
    from latent_gym.training import train
    from latent_gym.training.summary import format_training

    if not config.train.data:
        raise ValueError("--data is required (the dataset folder to train on)")
    result = train(config.train, config.lam)
    if int(os.environ.get("RANK", "0")) == 0:
        print(format_training(result))
    return 0
