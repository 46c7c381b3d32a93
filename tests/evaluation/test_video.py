from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from latent_gym.evaluation import write_video


def test_writes_a_readable_mp4_even_with_odd_sides(tmp_path):
    frames = [np.full((15, 17, 3), 20 * i, np.uint8) for i in range(5)]
    path = write_video(tmp_path / "clip.mp4", frames, fps=10)
    assert path.stat().st_size > 0 and [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    reader = imageio.get_reader(path)
    try:
        assert reader.get_meta_data()["fps"] == 10
        assert [frame.shape for frame in reader] == [(16, 18, 3)] * 5
    finally:
        reader.close()


def test_rejects_frames_that_are_not_one_size_of_uint8_images(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "a.mp4", [])
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        write_video(tmp_path / "a.mp4", [np.zeros((4, 4, 3), np.uint8), np.zeros((6, 4, 3), np.uint8)])
    assert not list(tmp_path.iterdir())
