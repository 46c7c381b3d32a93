"""Conversion and checking of the image batches a latent action model accepts.

Accepted: numpy (B, H, W, 3) uint8 or float in [0, 1]; torch (B, 3, H, W) float in [0, 1];
torch (B, H, W, 3) uint8. Outputs follow the input's kind (numpy in -> numpy out).
"""

from __future__ import annotations

import numpy as np
import torch


def to_model_images(images, image_size: int, name: str, device: torch.device) -> tuple[torch.Tensor, bool]:
    """Return (float tensor (B, 3, H, W) in [0, 1] on ``device``, whether the input was numpy)."""
    if isinstance(images, np.ndarray):
        _check_channels_last(images.shape, image_size, name)
        if images.dtype == np.uint8:  # uint8 is always finite: no value check
            return torch.from_numpy(np.ascontiguousarray(images)).to(device).permute(0, 3, 1, 2).float().div_(255.0), True
        if np.issubdtype(images.dtype, np.floating):
            tensor = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32)).to(device).permute(0, 3, 1, 2)
        else:
            raise ValueError(f"{name} must be uint8 or float in [0, 1], got dtype {images.dtype}")
        return _check_values(tensor, name), True
    if isinstance(images, torch.Tensor):
        if images.dtype == torch.uint8:
            _check_channels_last(tuple(images.shape), image_size, name)
            return images.to(device).permute(0, 3, 1, 2).float().div_(255.0), False
        if not images.is_floating_point():
            raise ValueError(f"{name} must be a float tensor in [0, 1] or uint8, got dtype {images.dtype}")
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"{name} must be a float tensor (B, 3, H, W), got shape {tuple(images.shape)}")
        if images.shape[2] != image_size or images.shape[3] != image_size:
            raise ValueError(
                f"{name} has image size {tuple(images.shape[2:])}; this model reads "
                f"{image_size}x{image_size} frames (resize them first)"
            )
        return _check_values(images.to(device=device, dtype=torch.float32), name), False
    raise ValueError(f"{name} must be a numpy array or torch tensor, got {type(images).__name__}")


def _check_channels_last(shape, image_size: int, name: str) -> None:
    if len(shape) == 3 and shape[-1] == 3:
        raise ValueError(f"{name} has shape {tuple(shape)}: one frame; pass a batch (B, H, W, 3), e.g. frame[None]")
    if len(shape) != 4 or shape[-1] != 3:
        raise ValueError(f"{name} must be a batch of RGB frames (B, H, W, 3), got shape {tuple(shape)}")
    if shape[1] != image_size or shape[2] != image_size:
        raise ValueError(
            f"{name} has image size {tuple(shape[1:3])}; this model reads {image_size}x{image_size} frames (resize them first)"
        )


def _check_values(tensor: torch.Tensor, name: str) -> torch.Tensor:
    if not torch.isfinite(tensor).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return tensor


def check_pair(obs: torch.Tensor, next_obs: torch.Tensor) -> None:
    if obs.shape[0] != next_obs.shape[0]:
        raise ValueError(f"obs and next_obs batch sizes differ: {obs.shape[0]} vs {next_obs.shape[0]}")


def to_model_latents(z, latent_dim: int, batch: int, device: torch.device) -> torch.Tensor:
    if isinstance(z, np.ndarray):
        z = torch.from_numpy(np.ascontiguousarray(z, dtype=np.float32))
    if not isinstance(z, torch.Tensor):
        raise ValueError(f"z must be a numpy array or torch tensor, got {type(z).__name__}")
    if z.ndim != 2 or z.shape[1] != latent_dim:
        raise ValueError(f"z must have shape (B, {latent_dim}), got {tuple(z.shape)}")
    if z.shape[0] != batch:
        raise ValueError(f"z has {z.shape[0]} rows but obs has {batch} frames")
    z = z.to(device=device, dtype=torch.float32)
    if not torch.isfinite(z).all():
        raise ValueError("z contains NaN or infinite values")
    return z
