"""``latent-gym export``: a recording or an annotated set as a LeRobotDataset v3.0 folder.

    latent-gym export DIR --to lerobot --out OUT [--frames png|av1|h264] [--fps N]

LeRobot's ``LeRobotDataset(repo_id, root=OUT)`` loads the folder; an annotation folder's latents
become the ``latent_action`` feature. See :mod:`latent_gym.data.lerobot_export`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import tyro

from latent_gym.data.lerobot_export import ExportConfig, export_lerobot


@dataclass(frozen=True)
class Config(ExportConfig):
    """Write a recording (``collect``, ``import``) or an annotated set (``annotate``) as a LeRobotDataset v3.0 folder."""

    data: Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="DIR")]
    """The recording folder, or an annotation folder (its latents become the ``latent_action`` feature)."""


FLAGS = {
    Config: {
        "show_progress": tyro.conf.arg(aliases=("--progress",)),  # so --no-progress, as in every command
    }
}


def run(config: ExportConfig) -> int:
    print(export_lerobot(config).summary())
    return 0
