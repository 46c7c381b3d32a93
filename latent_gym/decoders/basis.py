"""A latent action box fitted to annotated latents: the top principal directions, whitened.

A decoder's unit box ``[-1, 1]^d_z`` gives an exploring agent every direction of the latent space
alike, but the IDM latents a decoder is fitted on use only a few of them (on the RL benchmark's
LiftCube, 10 principal components hold 90% of the variance of 32 dimensions), so Gaussian noise in
the unit box mostly lands where the decoder never saw data (docs/latent-action-spaces.md, "Why
latent PPO lags"). A :class:`LatentBasis` is the box an agent acts in instead: an action
``a`` in ``[-1, 1]^k`` is the point

    u = clip(mean + sum_i a_i * stds * sigma_i * v_i, low, high)

of the decoder's unit box, for the ``k`` principal directions ``v_i`` of the annotated latents (in
the unit box), their standard deviations ``sigma_i`` and the annotated latents' mean and per-dimension
range ``[low, high]``. A unit action thus moves ``stds`` standard deviations of the data along a
direction it uses, and the zero action decodes like the latents' mean.

:func:`fit_latent_basis` fits one; ``basis.save(dir)`` / :func:`load_latent_basis` keep it as the
checkpoint directory every latent_gym model has (``config.json`` + ``model.safetensors``), so it
travels beside its decoder. :class:`~latent_gym.wrappers.LatentActionSpace` (``basis=...``) and
``gym.make("latent_gym/Latent-<Task>-v0", basis=...)`` act through it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from latent_gym.checkpoints import CheckpointMixin
from latent_gym.config_checks import check_int, config_from_dict, is_number


def components_for(explained_variance: np.ndarray, fraction: float) -> int:
    """The fewest leading principal components whose shares ``explained_variance`` (largest first,
    summing to 1) reach ``fraction`` of the variance."""
    if not is_number(fraction, 0.0) or not 0 < fraction <= 1:
        raise ValueError(f"the explained-variance fraction must lie in (0, 1], got {fraction!r}")
    cumulative = np.cumsum(np.asarray(explained_variance, dtype=np.float64))
    # The tolerance keeps a share that sums to the fraction up to rounding from needing one more.
    return int(min(np.searchsorted(cumulative, fraction - 1e-12) + 1, len(cumulative)))


@dataclass(frozen=True)
class LatentBasisConfig:
    """The shape of a fitted :class:`LatentBasis`."""

    latent_dim: int
    """d_z: size of the decoder's unit box the basis maps into."""
    dimension: int
    """k: principal directions kept, the size of the agent's action box ``[-1, 1]^k``."""
    stds: float = 2.0
    """Standard deviations of the annotated latents along a direction that a unit action spans."""

    def __post_init__(self) -> None:
        check_int("latent_dim", self.latent_dim)
        check_int("dimension", self.dimension)
        if self.dimension > self.latent_dim:
            raise ValueError(f"dimension must be at most latent_dim={self.latent_dim}, got {self.dimension!r}")
        if not is_number(self.stds, 0.0) or self.stds <= 0:
            raise ValueError(f"stds must be a positive finite number, got {self.stds!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LatentBasisConfig:
        return config_from_dict(cls, data, "latent basis config")


class LatentBasis(CheckpointMixin, nn.Module):
    """The whitened principal box of a set of unit-box latents (see the module's docstring).

    Buffers: ``mean`` (d_z,), ``components`` (k, d_z) orthonormal rows (largest variance first),
    ``scales`` (k,) = ``stds * sigma_i`` (the unit-box distance a unit action moves along each),
    ``low``/``high`` (d_z,) the annotated range, and ``explained_variance`` (k,) the kept
    directions' shares of the total variance.
    """

    checkpoint_format = "latent_gym.latent_basis"
    checkpoint_version = 1
    config_class = LatentBasisConfig

    def __init__(self, config: LatentBasisConfig):
        super().__init__()
        self.config = config
        d_z, k = config.latent_dim, config.dimension
        self.register_buffer("mean", torch.zeros(d_z))
        self.register_buffer("components", torch.eye(d_z)[:k].clone())
        self.register_buffer("scales", torch.ones(k))
        self.register_buffer("low", -torch.ones(d_z))
        self.register_buffer("high", torch.ones(d_z))
        self.register_buffer("explained_variance", torch.zeros(k))

    def save(self, directory: str | Path, extra: dict[str, Any] | None = None) -> Path:
        """Write config.json and model.safetensors into ``directory``; ``extra`` defaults to the fit report."""
        return super().save(directory, getattr(self, "checkpoint_extra", {}) if extra is None else extra)

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    @property
    def dimension(self) -> int:
        return self.config.dimension

    def forward(self, actions: torch.Tensor, clip: bool = True) -> torch.Tensor:
        """Unit-box latents (B, d_z) for box actions (B, k); ``clip=False`` neither clips the actions
        to ``[-1, 1]`` nor the latents to the annotated range (a policy's gradient would vanish there)."""
        if clip:
            actions = actions.clamp(-1.0, 1.0)
        units = self.mean + (actions * self.scales) @ self.components
        return torch.minimum(torch.maximum(units, self.low), self.high) if clip else units

    def unit_from_action(self, actions) -> np.ndarray:
        """Box actions (B, k) or (k,) -> the decoder's unit-box latents (float32), clipped as the wrappers clip."""
        from latent_gym.decoders.modeling import check_latent_batch

        batch, single = check_latent_batch(actions, self.dimension, "latent action (basis box [-1, 1])")
        with torch.no_grad():
            units = self(torch.from_numpy(batch).to(self.mean.device)).cpu().numpy()
        return units[0] if single else units

    def action_from_unit(self, units) -> np.ndarray:
        """Unit-box latents (B, d_z) or (d_z,) -> the box action (float32) whose point is their
        projection on the basis' span, clipped to ``[-1, 1]`` (the action an agent in the box takes for them)."""
        from latent_gym.decoders.modeling import check_latent_batch

        batch, single = check_latent_batch(units, self.latent_dim, "unit-box latent")
        mean, components = self.mean.cpu().numpy(), self.components.cpu().numpy()
        actions = np.clip((batch - mean) @ components.T / self.scales.cpu().numpy(), -1.0, 1.0).astype(np.float32)
        return actions[0] if single else actions


def fit_latent_basis(
    units: np.ndarray, explained_variance: float = 0.95, components: int | None = None, stds: float = 2.0
) -> LatentBasis:
    """The :class:`LatentBasis` of unit-box latents ``units`` (N, d_z) (``decoder.unit_from_latent``
    of annotated latents).

    Keeps ``components`` principal directions, or (None) the fewest that explain
    ``explained_variance`` of the variance; a unit action spans ``stds`` standard deviations along
    each. The fit report (points, threshold, the kept shares) is ``basis.checkpoint_extra``.
    """
    units = np.asarray(units, dtype=np.float64)
    if units.ndim != 2 or len(units) < 2 or not np.all(np.isfinite(units)):
        raise ValueError(f"units must be finite (N, d_z) latents with N >= 2, got shape {units.shape}")
    d_z = units.shape[1]
    eigenvalues, vectors = np.linalg.eigh(np.cov(units, rowvar=False).reshape(d_z, d_z))
    eigenvalues, vectors = np.clip(eigenvalues[::-1], 0.0, None), vectors[:, ::-1]
    total = float(eigenvalues.sum())
    if total <= 0:
        raise ValueError("the latents do not vary: a basis needs at least two distinct latents")
    shares = eigenvalues / total
    if components is None:
        k = components_for(shares, explained_variance)
    else:
        check_int("components", components)
        k = min(components, d_z)
    kept = eigenvalues[:k]
    if kept[-1] <= 1e-12 * total:
        raise ValueError(f"the latents vary along {int(np.sum(eigenvalues > 1e-12 * total))} directions, fewer than {k}")
    # eigh's eigenvectors have arbitrary signs: fix them (largest coordinate positive) so a refit matches.
    directions = vectors[:, :k].T
    directions *= np.sign(directions[np.arange(k), np.argmax(np.abs(directions), axis=1)])[:, None]
    basis = LatentBasis(LatentBasisConfig(latent_dim=d_z, dimension=k, stds=float(stds)))
    for name, value in (("mean", units.mean(0)), ("components", directions), ("scales", stds * np.sqrt(kept)),
                        ("low", units.min(0)), ("high", units.max(0)), ("explained_variance", shares[:k])):  # fmt: skip
        getattr(basis, name).copy_(torch.as_tensor(np.ascontiguousarray(value), dtype=torch.float32))
    basis.checkpoint_extra = {
        "points": len(units),
        "explained_variance_threshold": None if components is not None else float(explained_variance),
        "explained_variance_kept": float(shares[:k].sum()),
    }
    return basis.eval()


def load_latent_basis(directory: str | Path, device: str = "cpu") -> LatentBasis:
    """Load a basis written by ``basis.save(directory)``; its fit report is ``basis.checkpoint_extra``."""
    return LatentBasis.load(directory, device)
