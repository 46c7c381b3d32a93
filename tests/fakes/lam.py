"""A deterministic numpy stand-in for a latent action model, and a real LAM config small enough for tests."""

from __future__ import annotations

import numpy as np

from fakes.data import SQUARE_IMAGE_SIZE


class FakeLAM:
    """Deterministic stand-in for a LatentActionModel, counting its calls.

    IDM: z = the per-channel frame change weighted by a left-to-right ramp (3 values) and by a
    top-to-bottom ramp (3 values), so moving a patch right or down gives positive latents.
    FDM: o_t plus 0.8 times the change those latents imply, so gains vary step by step.
    Pure numpy: batched and one-by-one calls give bit-identical results.
    """

    latent_dim = 6

    def __init__(self, image_size: int = 16, can_predict: bool = True):
        self.image_size = image_size
        self.can_predict = can_predict
        self.encode_batches: list[int] = []
        self.predict_batches: list[int] = []
        ramp = np.linspace(-1.0, 1.0, image_size, dtype=np.float32)
        self.column_ramp = ramp[None, None, :, None]
        self.row_ramp = ramp[None, :, None, None]

    def _check(self, frames):
        assert frames.dtype == np.uint8 and frames.shape[1:] == (self.image_size, self.image_size, 3), frames.shape

    def encode(self, obs, next_obs):
        self._check(obs)
        self._check(next_obs)
        self.encode_batches.append(len(obs))
        change = (next_obs.astype(np.float32) - obs.astype(np.float32)) / 255.0
        by_column = (change * self.column_ramp).mean(axis=(1, 2))
        by_row = (change * self.row_ramp).mean(axis=(1, 2))
        return np.concatenate([by_column, by_row], axis=1).astype(np.float32)

    def predict(self, obs, z):
        self._check(obs)
        self.predict_batches.append(len(obs))
        implied = z[:, None, None, :3] * self.column_ramp + z[:, None, None, 3:] * self.row_ramp
        return np.clip(obs.astype(np.float32) / 255.0 + 0.8 * 3 * implied, 0.0, 1.0).astype(np.float32)


def tiny_config(**overrides):
    """A LAMConfig small enough to train a few steps in well under a second."""
    from latent_gym.lam import LAMConfig

    settings = dict(image_size=SQUARE_IMAGE_SIZE, latent_dim=4, width=8, depth=2, feature_dim=8)
    settings.update(overrides)
    small = {"vq": {"codebook_size": 8}, "sigreg": {"num_projections": 16}}.get(settings.get("regularizer"), {})
    settings["regularizer_options"] = {**small, **settings.get("regularizer_options", {})}
    return LAMConfig(**settings)
