"""Tiny synthetic data for the latent action model tests: a square moving on a dark floor."""

from __future__ import annotations

import numpy as np
import torch

from latent_gym.lam import LAMConfig

IMAGE_SIZE = 16


def moving_square_pairs(count: int, image_size: int = IMAGE_SIZE, seed: int = 0, max_shift: int = 2):
    """(obs, next_obs, shift): uint8 (N, H, W, 3) frames where a 4x4 square moves by shift (dx, dy)."""
    rng = np.random.default_rng(seed)
    obs = np.full((count, image_size, image_size, 3), 20, dtype=np.uint8)
    next_obs = obs.copy()
    shifts = rng.integers(-max_shift, max_shift + 1, size=(count, 2))
    side = 4
    for i, (dx, dy) in enumerate(shifts):
        x, y = rng.integers(max_shift, image_size - side - max_shift, size=2)
        obs[i, y:y + side, x:x + side] = (230, 180, 40)
        next_obs[i, y + dy:y + dy + side, x + dx:x + dx + side] = (230, 180, 40)
    return obs, next_obs, shifts.astype(np.float32)


def to_tensor(frames: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 255.0


def tiny_config(**overrides) -> LAMConfig:
    """A model small enough to train a few steps in well under a second."""
    settings = dict(image_size=IMAGE_SIZE, latent_dim=4, width=8, depth=2, feature_dim=8)
    settings.update(overrides)
    small = {"vq": {"codebook_size": 8}, "sigreg": {"num_projections": 16}}.get(settings.get("regularizer"), {})
    settings["regularizer_options"] = {**small, **settings.get("regularizer_options", {})}
    return LAMConfig(**settings)
