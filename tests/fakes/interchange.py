"""The interchange fixtures (tests/fixtures: LeRobotDataset folders and robomimic / LIBERO HDF5 files)
and checks shared by the import and export tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fixtures.fixture_data import CAMERAS, EPISODE_LENGTHS, FPS, IMAGE_SIZE, TASKS, fixture_episodes

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
LEROBOT_FIXTURES = {
    "v3.0 video": FIXTURES / "lerobot_v30_video",
    "v3.0 images": FIXTURES / "lerobot_v30_images",
    "v2.1 video": FIXTURES / "lerobot_v21_video",
    "v2.1 images": FIXTURES / "lerobot_v21_images",
}
ROBOMIMIC_FIXTURE = FIXTURES / "robomimic_square.hdf5"
LIBERO_FIXTURE = FIXTURES / "libero_square.hdf5"
VIDEO_TOLERANCE = 4.0
"""Mean absolute error (levels of 255) an MP4 round trip may leave in an episode's frames: AV1 or
H.264 at crf 30 in yuv420p measures 1.6-3.0 on the 32x32 fixtures (sharp-edged squares, the worst
case for halved colour resolution)."""

__all__ = [
    "CAMERAS",
    "EPISODE_LENGTHS",
    "FIXTURES",
    "FPS",
    "IMAGE_SIZE",
    "LEROBOT_FIXTURES",
    "LIBERO_FIXTURE",
    "ROBOMIMIC_FIXTURE",
    "TASKS",
    "VIDEO_TOLERANCE",
    "assert_close_frames",
    "fixture_episodes",
]


def assert_close_frames(decoded: np.ndarray, original: np.ndarray, tolerance: float = VIDEO_TOLERANCE) -> None:
    """``decoded`` frames are within ``tolerance`` of ``original`` on average, and each is closer to
    its own original than to the one before (where the two differ: no frame dropped or shifted)."""
    assert decoded.shape == original.shape and decoded.dtype == np.uint8
    error = np.abs(decoded.astype(np.int16) - original.astype(np.int16)).mean()
    assert error < tolerance, f"mean absolute error {error:.2f} levels"
    moved = np.any(original[1:] != original[:-1], axis=(1, 2, 3))  # frames that differ from the one before
    shifted = np.abs(decoded[1:].astype(np.int16) - original[:-1].astype(np.int16)).mean(axis=(1, 2, 3))
    aligned = np.abs(decoded[1:].astype(np.int16) - original[1:].astype(np.int16)).mean(axis=(1, 2, 3))
    assert np.all(aligned[moved] < shifted[moved]), "a frame matches the one before it better than itself"
