"""``latent-gym import``: a LeRobotDataset folder or a robomimic / LIBERO HDF5 file as a recording.

    latent-gym import SRC --out DIR --from lerobot|robomimic [--camera NAME] [--image-size N]
                      [--episodes I ...] [--no-actions]

The recording is latent_gym's own (what ``collect`` writes), read by every command that reads a
collection; ``DIR/import.json`` and each episode's latent_gym.json say where it came from and
whether its frames passed through a lossy codec. See :mod:`latent_gym.data.importing`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import tyro

from latent_gym.data.importing import ImportConfig, import_dataset


@dataclass(frozen=True)
class Config(ImportConfig):
    """Turn a LeRobotDataset folder or a robomimic / LIBERO HDF5 file into a latent_gym recording."""

    src: Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="SRC")]
    """The dataset: a LeRobotDataset folder (holding meta/info.json) or a robomimic / LIBERO .hdf5 file."""


FLAGS = {
    Config: {
        "source_format": tyro.conf.arg(name="from"),
        "show_progress": tyro.conf.arg(aliases=("--progress",)),  # so --no-progress, as in every command
    }
}


def run(config: ImportConfig) -> int:
    print(import_dataset(config).summary())
    return 0
