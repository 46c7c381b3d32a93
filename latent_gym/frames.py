"""Frames: uint8 HxWx3 at the library's edges, resized and turned into model tensors here only.

Envs, datasets and wrappers hand frames around as numpy uint8 ``(H, W, 3)`` or ``(B, H, W, 3)``
(top row first). Models read float ``(B, 3, H, W)`` tensors in [0, 1]. Everything in between goes
through this module: one check of what a frame batch is, one resize (``cv2.INTER_AREA``, which
averages pixels when shrinking so small models see unaliased frames), one conversion each way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces


def is_image_space(space: Any) -> bool:
    """Whether ``space`` holds HxWx3 uint8 frames."""
    return isinstance(space, spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3 and space.shape[-1] == 3


def as_uint8_batch(frames, name: str = "frames") -> np.ndarray:
    """``frames`` as a uint8 (B, H, W, 3) numpy batch; one (H, W, 3) frame gets a batch axis.

    uint8 passes through; floats in [0, 1] are rounded to 0..255. Anything else is refused by name.
    """
    array = np.asarray(frames)
    if array.ndim == 3:
        array = array[None]
    if array.ndim != 4 or array.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (B, H, W, 3) or (H, W, 3), got {np.shape(frames)}")
    if array.dtype == np.uint8:
        return array
    if not np.issubdtype(array.dtype, np.floating):
        raise ValueError(f"{name} must be uint8 (or float in [0, 1]), got dtype {array.dtype}")
    if not np.isfinite(array).all() or array.min(initial=0.0) < 0 or array.max(initial=0.0) > 1:
        raise ValueError(f"{name} are float but not finite values in [0, 1]")
    return np.rint(array * 255.0).astype(np.uint8)


def resize_frames(frames, size: int, name: str = "frames") -> np.ndarray:
    """uint8 (B, size, size, 3) of ``frames`` (see :func:`as_uint8_batch`); a no-op at that size.

    Non-square frames become square directly (aspect ratio not kept), as recorded frames are.
    """
    batch = as_uint8_batch(frames, name)
    if batch.shape[1:3] == (size, size):
        return batch
    import cv2

    return np.stack([cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA) for frame in batch])


def frames_to_tensor(frames, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """uint8 (B, H, W, 3) frames (numpy or torch) -> (B, 3, H, W) on the [0, 1] scale.

    Copied to ``device`` as uint8 first (a quarter of the bytes of float32), converted there.
    """
    tensor = frames if isinstance(frames, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(frames))
    if tensor.dtype != torch.uint8 or tensor.ndim != 4 or tensor.shape[-1] != 3:
        raise ValueError(f"frames must be uint8 (B, H, W, 3), got {tensor.dtype} of shape {tuple(tensor.shape)}")
    return tensor.to(device).permute(0, 3, 1, 2).to(dtype).div_(255.0)


def tensor_to_frames(images: torch.Tensor) -> np.ndarray:
    """(B, 3, H, W) float in [0, 1] -> numpy uint8 (B, H, W, 3) (clamped and rounded)."""
    return (images.detach().clamp(0, 1) * 255).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()
