"""Latent-action regularizers of the paper, selected by name from :data:`~latent_gym.lam.registries.REGULARIZERS`.

``build(name, latent_dim=..., seed=0, **options)`` returns a module whose ``forward(h)`` takes
the raw IDM output ``h`` of width ``module.input_dim`` and returns ``(z, info)``: the regularized
latent actions (B, d_z) and a dict holding ``info["loss"]`` (L_reg, a scalar tensor) plus
detached statistics. Training mode samples / updates codebooks; eval mode is deterministic.

A new regularizer is a module defining a :class:`Regularizer` subclass (and a frozen dataclass
of its options, or :class:`NoOptions`) under ``@REGULARIZERS.register(name, config=...,
recommended_weight=...)``; once that module is imported, ``LAMConfig(regularizer=name)`` builds
and trains it.
"""

from __future__ import annotations

from typing import Any

from latent_gym.config_checks import config_from_dict
from latent_gym.lam.registries import REGULARIZERS
from latent_gym.lam.regularizers.base import NoOptions, Regularizer
from latent_gym.lam.regularizers.continuous import (
    AERegularizer,
    SIGRegConfig,
    SIGRegRegularizer,
    SparsityConfig,
    SparsityRegularizer,
    VAERegularizer,
    epps_pulley,
)
from latent_gym.lam.regularizers.vq import VQConfig, VQRegularizer

__all__ = [
    "REGULARIZERS",
    "AERegularizer",
    "NoOptions",
    "Regularizer",
    "SIGRegConfig",
    "SIGRegRegularizer",
    "SparsityConfig",
    "SparsityRegularizer",
    "VAERegularizer",
    "VQConfig",
    "VQRegularizer",
    "build",
    "epps_pulley",
    "options_of",
]


def options_of(name: str, options: dict[str, Any] | None = None):
    """The registered options dataclass of regularizer ``name`` filled from ``options``
    (ValueError for an unknown name, an unknown option or a bad value)."""
    return config_from_dict(REGULARIZERS[name].config, dict(options or {}), f"{name!r} regularizer option")


def build(name: str, latent_dim: int, seed: int = 0, **options) -> Regularizer:
    """Instantiate the regularizer registered under ``name`` with its ``options``."""
    return REGULARIZERS[name].target(latent_dim, options_of(name, options), seed)
