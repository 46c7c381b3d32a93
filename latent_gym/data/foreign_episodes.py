"""Episodes of other projects' datasets (LeRobot, robomimic / LIBERO), as their readers hand them over.

A reader (:class:`latent_gym.data.lerobot.LeRobotReader`, :class:`latent_gym.data.robomimic.RobomimicReader`)
opens a dataset, says what it holds (:class:`ForeignDataset`) before any frame is decoded, so that
``latent-gym import`` checks every flag against it before it writes anything, and then reads one
episode at a time (:class:`ForeignEpisode`). :mod:`latent_gym.data.importing` writes those as a
recording through the one recording writer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ForeignDataset:
    """What a dataset of another format holds, read from its metadata alone."""

    format: str
    """``lerobot`` or ``robomimic``."""
    version: str
    """The layout: ``v2.0``, ``v2.1`` or ``v3.0`` (LeRobot's codebase_version), ``robomimic`` or ``libero``."""
    path: Path
    """The dataset folder or file."""
    name: str
    """A short name of the dataset (its folder or file stem, or the task its files name)."""
    cameras: tuple[str, ...]
    """Every camera stream, by the key the dataset uses."""
    camera: str
    """The camera frames are read from, by its key."""
    camera_name: str
    """Its short name, which the recording keeps (``front`` for LeRobot's ``observation.images.front``)."""
    frame_shape: tuple[int, int, int]
    """(H, W, 3) of that camera's frames as stored."""
    action_dim: int | None
    """Size of one action; None when the dataset has no actions."""
    episode_lengths: dict[int, int]
    """Frames per episode, by the dataset's own episode index (LeRobot ``episode_index``, robomimic ``demo_<k>``)."""
    fps: float | None
    """Frames per second, where the dataset says."""
    lossy_frames: bool
    """Whether the stored frames passed through a lossy codec (video, JPEG)."""
    frame_encoding: str
    """How the camera's frames are stored: ``av1``, ``h264`` (MP4 codecs), ``png``, ``jpeg`` or ``raw``."""


@dataclass(frozen=True)
class ForeignEpisode:
    """One episode read from a foreign dataset, in the recording's convention: T + 1 frames, T steps."""

    index: int
    """The dataset's own index of the episode."""
    pixels: np.ndarray
    """(T+1, S, S, 3) uint8 frames, already resized and upright."""
    actions: np.ndarray | None
    """(T, d_a) float32: a_t took o_t to o_t+1; None when the dataset has no actions."""
    rewards: np.ndarray
    """(T,) float64 reward after each step (zeros where the dataset has none)."""
    is_success: np.ndarray
    """(T+1,) bool: at reset, then after each step (all False where the dataset does not say)."""
    instruction: str
    """The episode's language instruction ('' where the dataset has none)."""
    state: np.ndarray | None = None
    """(T+1, d_s) proprioceptive state, where the dataset has one (LeRobot ``observation.state``)."""


class ForeignReader(Protocol):
    """What :func:`latent_gym.data.importing.import_dataset` needs of a reader."""

    dataset: ForeignDataset

    def read(self, index: int, image_size: int | None) -> ForeignEpisode:
        """Episode ``index`` with frames resized to ``image_size`` squares (None: as stored)."""
        ...

    def close(self) -> None: ...


def resolve_camera(requested: str | None, cameras: Sequence[str], aliases, where: Path) -> str:
    """The camera key ``requested`` names among ``cameras`` (the first one when None).

    ``aliases(key)`` lists the other names a key answers to (LeRobot's ``front`` for
    ``observation.images.front``, robomimic's ``agentview`` for ``agentview_image``).
    """
    if not cameras:
        raise ValueError(f"{where} has no camera stream (no HxWx3 uint8 frames)")
    if requested is None:
        return cameras[0]
    for key in cameras:
        if requested == key or requested in aliases(key):
            return key
    raise ValueError(f"--camera {requested!r} is not a camera of {where}; it has {', '.join(cameras)}")
