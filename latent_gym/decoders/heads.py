"""Decoder heads, registered by name (``DecoderConfig.kind``): each maps the decoder's input
features (standardized z, plus o_t features when conditioned) to standardized actions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from torch import nn

from latent_gym.registry import Registry


@dataclass(frozen=True)
class RegisteredHead:
    name: str
    target: Callable[..., nn.Module]
    """``target(in_dim, out_dim, config)`` -> the head module, ``config`` the DecoderConfig."""


HEADS: Registry[RegisteredHead] = Registry("kind", RegisteredHead)


@HEADS.register("linear")
def linear_head(in_dim: int, out_dim: int, config) -> nn.Module:
    """One affine layer (``hidden_sizes`` is ignored)."""
    return nn.Linear(in_dim, out_dim)


def mlp(in_dim: int, hidden_sizes: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Linear layers of ``hidden_sizes`` with GELU between them, then an affine output layer
    (the one MLP shape of decoder and policy heads, so a policy's head exports as a decoder)."""
    layers: list[nn.Module] = []
    width = in_dim
    for hidden in hidden_sizes:
        layers += [nn.Linear(width, hidden), nn.GELU()]
        width = hidden
    return nn.Sequential(*layers, nn.Linear(width, out_dim))


@HEADS.register("mlp")
def mlp_head(in_dim: int, out_dim: int, config) -> nn.Module:
    """Hidden layers of ``config.hidden_sizes`` with GELU, then an affine output layer."""
    return mlp(in_dim, tuple(config.hidden_sizes), out_dim)
