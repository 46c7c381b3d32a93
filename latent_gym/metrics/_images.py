"""Image batches for the metrics: float64 torch tensors (B, 3, H, W), and resizing to a LAM's size."""

from __future__ import annotations

import numpy as np
import torch


def is_uint8(images) -> bool:
    if isinstance(images, torch.Tensor):
        return images.dtype == torch.uint8
    return np.asarray(images).dtype == np.uint8


def as_batch(images, name: str) -> tuple[torch.Tensor, bool]:
    """Return ``images`` as a float64 tensor (B, C, H, W) of raw values, plus whether a batch
    axis was added (a single image came in).

    Accepts numpy or torch images (B, H, W, 3) or (H, W, 3), and torch (B, 3, H, W).
    """
    tensor = images if isinstance(images, torch.Tensor) else torch.from_numpy(np.asarray(images))
    if tensor.dtype == torch.bool or tensor.is_complex():
        raise TypeError(f"{name} must hold uint8 or float pixels, got dtype {tensor.dtype}")
    single = tensor.ndim == 3
    if single:
        tensor = tensor.unsqueeze(0)
    if tensor.ndim != 4:
        raise ValueError(f"{name} must have shape (B, H, W, 3) or (H, W, 3), got {tuple(tensor.shape)}")
    if tensor.shape[-1] == 3:
        tensor = tensor.permute(0, 3, 1, 2)
    elif tensor.shape[1] != 3:
        raise ValueError(f"{name} must have 3 colour channels (last axis, or axis 1 for torch), got shape {tuple(tensor.shape)}")
    can_be_nan = tensor.is_floating_point()
    # Contiguous once here: the blur's matrix products would otherwise copy every map.
    tensor = tensor.to(torch.float64).contiguous()
    if can_be_nan and not torch.isfinite(tensor).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return tensor, single


def as_unit_pair(x, y, names: tuple[str, str] = ("x", "y")) -> tuple[torch.Tensor, torch.Tensor, bool, float]:
    """Both batches as float64 (B, 3, H, W) on one scale, with the data range of that scale.

    Two uint8 batches keep their raw 0..255 values (data range 255). Otherwise uint8 batches
    are divided by 255 so that they share the [0, 1] scale of the float batch (data range 1).
    """
    both_uint8 = is_uint8(x) and is_uint8(y)
    xt, single_x = as_batch(x, names[0])
    yt, single_y = as_batch(y, names[1])
    if xt.shape != yt.shape:
        raise ValueError(
            f"{names[0]} and {names[1]} must have the same shape, got {tuple(xt.shape)} and {tuple(yt.shape)} (as B, C, H, W)"
        )
    if both_uint8:
        return xt, yt, single_x and single_y, 255.0
    if is_uint8(x):
        xt = xt / 255.0
    if is_uint8(y):
        yt = yt / 255.0
    if yt.device != xt.device:
        yt = yt.to(xt.device)
    return xt, yt, single_x and single_y, 1.0


def to_output(values: torch.Tensor, like, single: bool):
    """Per-sample values as numpy float64 for numpy inputs, torch for torch inputs."""
    if single:
        values = values[0]
    if isinstance(like, torch.Tensor):
        return values
    return values.detach().cpu().numpy()
