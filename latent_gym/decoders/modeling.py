"""Decoders from latent actions (optionally with the current frame) to physical actions."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from latent_gym.checkpoints import CheckpointMixin
from latent_gym.decoders.config import DecoderConfig
from latent_gym.decoders.heads import HEADS
from latent_gym.frames import frames_to_tensor, resize_frames


def check_latent_batch(latents, latent_dim: int, what: str = "latent action") -> tuple[np.ndarray, bool]:
    """Return ``latents`` as a float32 (B, d_z) array and whether the input was a single vector.

    Raises ValueError naming the problem for a wrong shape or non-finite values.
    """
    array = np.asarray(latents, dtype=np.float32)
    single = array.ndim == 1
    batch = array[None] if single else array
    if batch.ndim != 2 or batch.shape[1] != latent_dim:
        raise ValueError(f"{what} must have shape ({latent_dim},) or (B, {latent_dim}), got shape {array.shape}")
    if not np.all(np.isfinite(batch)):
        bad = np.argwhere(~np.isfinite(batch))[0].tolist()
        raise ValueError(f"{what} must be finite, got {batch[tuple(bad)]} at index {bad}")
    return batch, single


class ObsEncoder(nn.Module):
    """A small conv encoder of o_t: three stride-2 convs, pooled to 4x4, then a linear layer."""

    def __init__(self, feature_dim: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(3, 16, 4, stride=2, padding=1), nn.GELU(),
            nn.Conv2d(16, 32, 4, stride=2, padding=1), nn.GELU(),
            nn.Conv2d(32, 64, 4, stride=2, padding=1), nn.GELU(),
            nn.AdaptiveAvgPool2d(4), nn.Flatten(),
            nn.Linear(64 * 16, feature_dim), nn.GELU(),
        )  # fmt: skip

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.net(frames)


class LatentActionDecoder(CheckpointMixin, nn.Module):
    """Maps latent actions z (in the LAM's units) and optionally o_t to physical actions.

    Normalization statistics live in buffers so they travel with the weights: inputs are
    standardized with the training latents' mean/std, outputs un-standardized with the
    actions' mean/std, and ``latent_low``/``latent_high`` is the per-dim latent range that
    the unit box [-1, 1] of :class:`~latent_gym.wrappers.LatentActionSpace` maps onto.
    ``save(dir)`` / ``load(dir)`` come from :class:`~latent_gym.checkpoints.CheckpointMixin`.
    """

    checkpoint_format = "latent_gym.decoder"
    checkpoint_version = 2
    config_class = DecoderConfig

    @classmethod
    def missing_checkpoint_hint(cls, directory):
        # Version 1 wrote a file pair, decoder.safetensors + decoder.json, instead of a directory.
        stem = directory.with_suffix("") if directory.suffix in (".safetensors", ".json") else directory
        if any(stem.with_name(stem.name + suffix).is_file() for suffix in (".safetensors", ".json")):
            return (
                f"; {str(stem)!r}.safetensors/.json is a decoder in the old two-file layout, which this "
                "latent_gym no longer reads: refit it into a directory with `latent-gym fit-decoder "
                f"--lam LAM_DIR --data DATA_DIR --out {stem}`"
            )
        return ""

    def __init__(self, config: DecoderConfig):
        super().__init__()
        self.config = config
        d_z, d_a = config.latent_dim, config.action_dim
        self.obs_encoder = ObsEncoder(config.obs_feature_dim) if config.condition_on_obs else None
        in_dim = d_z + (config.obs_feature_dim if config.condition_on_obs else 0)
        self.head = HEADS[config.kind].target(in_dim, d_a, config)
        self.register_buffer("latent_mean", torch.zeros(d_z))
        self.register_buffer("latent_std", torch.ones(d_z))
        self.register_buffer("latent_low", -torch.ones(d_z))
        self.register_buffer("latent_high", torch.ones(d_z))
        self.register_buffer("action_mean", torch.zeros(d_a))
        self.register_buffer("action_std", torch.ones(d_a))

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    @property
    def action_dim(self) -> int:
        return self.config.action_dim

    @property
    def condition_on_obs(self) -> bool:
        return self.config.condition_on_obs

    # ---------------------------------------------------------------- statistics
    @torch.no_grad()
    def set_statistics(self, latents: np.ndarray, actions: np.ndarray, range_quantile: float = 0.0) -> None:
        """Set the normalization buffers from training latents (N, d_z) and actions (N, d_a)."""
        z = torch.as_tensor(np.asarray(latents, dtype=np.float32))
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32))
        self.latent_mean.copy_(z.mean(0))
        self.latent_std.copy_(z.std(0, unbiased=False).clamp_min(1e-6))
        self.latent_low.copy_(torch.quantile(z, range_quantile, dim=0))
        self.latent_high.copy_(torch.quantile(z, 1.0 - range_quantile, dim=0))
        self.action_mean.copy_(a.mean(0))
        self.action_std.copy_(a.std(0, unbiased=False).clamp_min(1e-6))

    def latent_from_unit(self, unit: torch.Tensor) -> torch.Tensor:
        """Map unit-box latent actions in [-1, 1] onto the latent range seen in training."""
        return self.latent_low + (unit + 1.0) * 0.5 * (self.latent_high - self.latent_low)

    def unit_from_latent(self, latents: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`latent_from_unit` for latents (B, d_z) in the LAM's units, clipped to [-1, 1]
        (the unit-box action an agent in :class:`~latent_gym.wrappers.LatentActionSpace` would take)."""
        batch, _ = check_latent_batch(latents, self.latent_dim, "latent")
        low, high = self.latent_low.cpu().numpy(), self.latent_high.cpu().numpy()
        return np.clip(2.0 * (batch - low) / np.maximum(high - low, 1e-6) - 1.0, -1.0, 1.0).astype(np.float32)

    # ----------------------------------------------------------------- inference
    def forward(self, latents: torch.Tensor, frames: torch.Tensor | None = None) -> torch.Tensor:
        """Physical actions (B, d_a) for latents (B, d_z) and, if conditioned, frames (B, 3, S, S)."""
        features = (latents - self.latent_mean) / self.latent_std
        if self.obs_encoder is not None:
            if frames is None:
                raise ValueError("this decoder is conditioned on o_t (condition_on_obs=True): pass the current frames")
            features = torch.cat([features, self.obs_encoder(frames)], dim=-1)
        return self.head(features) * self.action_std + self.action_mean

    def _decode(self, latents, frames, from_unit: bool) -> np.ndarray:
        what = "latent action (unit box [-1, 1])" if from_unit else "latent"
        batch, single = check_latent_batch(latents, self.latent_dim, what)
        frame_tensor = None
        if self.obs_encoder is not None:
            if frames is None:
                raise ValueError("this decoder is conditioned on o_t (condition_on_obs=True): pass the current frames")
            frame_tensor = frames_to_tensor(resize_frames(frames, self.config.obs_image_size))
            if frame_tensor.shape[0] != batch.shape[0]:
                raise ValueError(f"got {batch.shape[0]} latent actions but {frame_tensor.shape[0]} frames")
        device = self.latent_mean.device
        with torch.no_grad():
            z = torch.from_numpy(batch).to(device)
            if from_unit:
                z = self.latent_from_unit(z.clamp(-1.0, 1.0))
            actions = self(z, None if frame_tensor is None else frame_tensor.to(device)).cpu().numpy()
        return actions[0] if single else actions

    def decode(self, unit_latents, frames=None) -> np.ndarray:
        """Unit-box latent actions (d_z,) or (B, d_z) in [-1, 1] -> physical actions (numpy float32).

        Values outside [-1, 1] are clipped to it (the range seen in training). ``frames`` are
        the current HxWx3 frames, one per latent action, for o_t-conditioned decoders.
        """
        return self._decode(unit_latents, frames, from_unit=True)

    def decode_latent(self, latents, frames=None) -> np.ndarray:
        """Like :meth:`decode` but for latents in the LAM's own units (what ``lam.encode`` returns)."""
        return self._decode(latents, frames, from_unit=False)
