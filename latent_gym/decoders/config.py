"""Typed, validated configs of latent-to-physical action decoders and of their fitting."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from latent_gym.config_checks import check_int, config_from_dict
from latent_gym.decoders.heads import HEADS


@dataclass(frozen=True)
class DecoderConfig:
    """Architecture of a decoder that maps a latent action z (optionally with o_t) to a_t."""

    latent_dim: int
    """d_z: size of the latent actions the decoder reads; must equal the LAM's latent_dim."""
    action_dim: int
    """d_a: size of the physical actions it writes; must equal the env's action size."""
    kind: str = "mlp"
    """Head registered in ``latent_gym.decoders.heads.HEADS``: "linear" (one affine layer) or
    "mlp" (hidden layers of ``hidden_sizes`` with GELU)."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Widths of the MLP's hidden layers (ignored when ``kind == "linear"``)."""
    condition_on_obs: bool = False
    """Also read the current frame o_t through a small conv encoder concatenated with z."""
    obs_image_size: int = 64
    """Side o_t is resized to before the conv encoder (only with ``condition_on_obs``)."""
    obs_feature_dim: int = 64
    """Size of the conv encoder's feature vector (only with ``condition_on_obs``)."""

    def __post_init__(self) -> None:
        check_int("latent_dim", self.latent_dim)
        check_int("action_dim", self.action_dim)
        HEADS.check(self.kind)
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        for width in self.hidden_sizes:
            check_int("every hidden size", width)
        if self.kind == "mlp" and not self.hidden_sizes:
            raise ValueError("an mlp decoder needs at least one hidden size, got hidden_sizes=()")
        if not isinstance(self.condition_on_obs, bool):
            raise ValueError(f"condition_on_obs must be a bool, got {self.condition_on_obs!r}")
        check_int("obs_image_size", self.obs_image_size, minimum=16)
        check_int("obs_feature_dim", self.obs_feature_dim)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["hidden_sizes"] = list(self.hidden_sizes)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DecoderConfig:
        return config_from_dict(cls, data, "decoder config")


@dataclass(frozen=True)
class FitConfig:
    """How a decoder is fitted on (IDM latent, physical action) pairs."""

    steps: int = 1000
    """Optimizer steps (AdamW)."""
    lr: float = 1e-3
    """Learning rate."""
    batch_size: int = 256
    """Pairs per step (sampled with replacement when the set is smaller)."""
    weight_decay: float = 1e-2
    """AdamW decoupled weight decay."""
    seed: int = 0
    """Seed of initialization, batch sampling and the episode split."""
    val_fraction: float = 0.2
    """Fraction of episodes held out to report the physical-action error on."""
    early_stopping_fraction: float = 0.15
    """Fraction of the training episodes set aside to pick the step with the lowest error
    (checked every ``eval_every`` steps); 0 keeps the last step. Needs >= 3 training episodes."""
    eval_every: int = 50
    """Steps between early-stopping checks."""
    range_quantile: float = 0.0
    """The latent range [-1, 1] maps to is the [q, 1-q] quantile of the training latents per
    dim (0 = min/max; a small q such as 0.01 ignores outliers)."""

    def __post_init__(self) -> None:
        check_int("steps", self.steps)
        check_int("batch_size", self.batch_size)
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a positive finite number, got {self.lr!r}")
        if not (isinstance(self.weight_decay, (int, float)) and self.weight_decay >= 0):
            raise ValueError(f"weight_decay must be a non-negative number, got {self.weight_decay!r}")
        if not (isinstance(self.val_fraction, (int, float)) and 0 <= self.val_fraction < 1):
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction!r}")
        if not (isinstance(self.early_stopping_fraction, (int, float)) and 0 <= self.early_stopping_fraction < 1):
            raise ValueError(f"early_stopping_fraction must be in [0, 1), got {self.early_stopping_fraction!r}")
        check_int("eval_every", self.eval_every)
        if not (isinstance(self.range_quantile, (int, float)) and 0 <= self.range_quantile < 0.5):
            raise ValueError(f"range_quantile must be in [0, 0.5), got {self.range_quantile!r}")
