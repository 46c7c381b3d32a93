"""Shared base of the latent regularizers and their registry."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn


@contextlib.contextmanager
def evaluating(module: nn.Module):
    """Run the block with ``module`` in eval mode, restoring its train flag afterwards."""
    was_training = module.training
    if not was_training:  # the common inference case; eval() walks every submodule
        yield
        return
    module.eval()
    try:
        yield
    finally:
        module.train(was_training)


@dataclass(frozen=True)
class NoOptions:
    """Options of a regularizer that has none."""


class Regularizer(nn.Module):
    """Maps the raw IDM output (B, input_dim) to latent actions (B, latent_dim) plus L_reg.

    Subclasses take ``(latent_dim, options, seed)``: ``options`` an instance of the config class
    they were registered with, ``seed`` the LAM's seed (for regularizers that draw randomness)."""

    def __init__(self, latent_dim: int, options: Any = None, seed: int = 0) -> None:
        super().__init__()
        if not isinstance(latent_dim, int) or latent_dim < 1:
            raise ValueError(f"latent_dim must be a positive int, got {latent_dim!r}")
        self.latent_dim = latent_dim

    @property
    def input_dim(self) -> int:
        """Width the IDM head must produce (2 * d_z for the VAE's mean and log-variance)."""
        return self.latent_dim

    def _check(self, h: torch.Tensor) -> None:
        if h.ndim != 2 or h.shape[1] != self.input_dim:
            raise ValueError(f"{type(self).__name__} expects raw latents (B, {self.input_dim}), got {tuple(h.shape)}")

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        raise NotImplementedError

    def latent(self, h: torch.Tensor) -> torch.Tensor:
        """The deterministic latent action of ``forward`` in eval mode (what ``encode`` uses).

        This default runs the eval-mode forward; the built-in regularizers override it to skip
        L_reg and the statistics on the inference path of env loops."""
        with evaluating(self):
            return self(h)[0]


class PassThroughLatent:
    """Mixin for regularizers whose latent action is the raw IDM output itself (they only add
    L_reg): the inference path returns h without computing the loss."""

    def latent(self, h: torch.Tensor) -> torch.Tensor:
        self._check(h)
        return h
