"""What :class:`~latent_gym.wrappers.LatentActionSpace` needs from a decoder, so any head
(a fitted :class:`~latent_gym.decoders.LatentActionDecoder`, a policy's action head) plugs in."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Decoder(Protocol):
    """Maps unit-box latent actions (optionally with the current frames) to physical actions."""

    latent_dim: int
    """d_z: size of the latent actions it reads (the wrapper's action space is Box(-1, 1, (d_z,)))."""
    action_dim: int
    """d_a: size of the physical actions it writes; must equal the env's action size."""
    condition_on_obs: bool
    """True if ``decode`` reads the current frames o_t (the wrapper then passes them)."""

    def decode(self, unit_latents: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
        """Latent actions (B, d_z) in [-1, 1] and, if conditioned, frames (B, H, W, 3) uint8 ->
        physical actions (B, d_a)."""
