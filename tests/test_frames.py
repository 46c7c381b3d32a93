"""The one frames module: checks, resize and conversions (latent_gym/frames.py)."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from latent_gym.frames import as_uint8_batch, frames_to_tensor, is_image_space, resize_frames, tensor_to_frames


def test_is_image_space_wants_uint8_hxwx3():
    assert is_image_space(spaces.Box(0, 255, (8, 8, 3), np.uint8))
    assert not is_image_space(spaces.Box(0, 1, (8, 8, 3), np.float32))
    assert not is_image_space(spaces.Box(0, 255, (8, 8), np.uint8))


def test_a_single_frame_gets_a_batch_axis_and_floats_in_unit_range_are_rounded():
    frame = np.full((4, 4, 3), 0.5, dtype=np.float32)
    batch = as_uint8_batch(frame)
    assert batch.shape == (1, 4, 4, 3) and batch.dtype == np.uint8 and (batch == 128).all()


@pytest.mark.parametrize(
    "bad, problem",
    [(np.zeros((4, 4)), "shape"), (np.full((1, 4, 4, 3), 2.0), r"\[0, 1\]"), (np.zeros((1, 4, 4, 3), np.int32), "dtype")],
)
def test_bad_frames_are_named(bad, problem):
    with pytest.raises(ValueError, match=problem):
        as_uint8_batch(bad, name="obs")


def test_resize_averages_pixels_and_is_a_no_op_at_size():
    frames = np.full((2, 32, 32, 3), 200, np.uint8)
    frames[:, :, :16] = 40
    small = resize_frames(frames, 16)
    assert small.shape == (2, 16, 16, 3) and small.dtype == np.uint8
    assert abs(small.mean() - frames.mean()) < 1.0
    assert resize_frames(frames, 32) is frames


def test_model_tensor_round_trip():
    frames = np.random.default_rng(0).integers(0, 256, (3, 8, 8, 3), dtype=np.uint8)
    tensor = frames_to_tensor(frames)
    assert tensor.shape == (3, 3, 8, 8) and tensor.dtype == torch.float32 and 0 <= tensor.min() and tensor.max() <= 1
    np.testing.assert_array_equal(tensor_to_frames(tensor), frames)
    assert frames_to_tensor(torch.from_numpy(frames), dtype=torch.float64).dtype == torch.float64
    with pytest.raises(ValueError, match="uint8"):
        frames_to_tensor(frames.astype(np.float32))
