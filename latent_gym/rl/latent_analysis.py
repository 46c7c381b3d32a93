"""What a latent action space offers an RL agent, measured (``benchmarks/latent_space_analysis.py``).

An agent in :class:`~latent_gym.wrappers.LatentActionSpace` acts in the unit box ``[-1, 1]^d_z``
and explores with Gaussian noise there; the decoder turns each point into a physical action. Three
questions decide whether that box is a good place to explore, and each has a helper here:

- how the data fills the box: :func:`latent_spread` of the annotated expert latents (per-dimension
  range and std, the covariance's PCA spectrum, participation ratio and effective rank);
- what an exploration step does to the physical action: :func:`step_effect` of Gaussian steps
  around given points, through any ``act`` (a decoder's ``decode``, or the identity for the
  physical box), with the share of steps clipped to the box and of actions at their bounds;
- which physical actions the decoder reaches: :func:`bin_coverage` of each action dimension's
  interval and :func:`nearest_distances` from target actions to a decoded set (or from
  exploration's latents to the annotated ones, against their own :func:`neighbour_spacing`: how
  far off the data the decoder is asked to act).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


# ------------------------------------------------------------------------------ the data in the box
def covariance_spectrum(points: np.ndarray) -> np.ndarray:
    """Eigenvalues of the covariance of ``points`` (N, d), largest first (rounding's negatives set to 0)."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or len(points) < 2:
        raise ValueError(f"points must be (N, d) with N >= 2, got shape {points.shape}")
    eigenvalues = np.linalg.eigvalsh(np.cov(points, rowvar=False).reshape(points.shape[1], points.shape[1]))
    return np.clip(eigenvalues[::-1], 0.0, None)


def participation_ratio(eigenvalues: np.ndarray) -> float:
    """``(sum l)^2 / sum l^2``: d for variance spread evenly over d directions, 1 for one direction."""
    eigenvalues = np.asarray(eigenvalues, dtype=np.float64)
    squares = float(np.sum(eigenvalues**2))
    return float(np.sum(eigenvalues) ** 2 / squares) if squares > 0 else 0.0


def effective_rank(eigenvalues: np.ndarray) -> float:
    """``exp(entropy of l / sum l)`` (Roy and Vetterli, 2007): like the participation ratio, d for
    an even spread, but weighs small eigenvalues more."""
    eigenvalues = np.asarray(eigenvalues, dtype=np.float64)
    total = float(np.sum(eigenvalues))
    if total <= 0:
        return 0.0
    shares = eigenvalues[eigenvalues > 0] / total
    return float(np.exp(-np.sum(shares * np.log(shares))))


@dataclass(frozen=True)
class LatentSpread:
    """How a set of unit-box latents (N, d_z) fills ``[-1, 1]^d_z`` (uniform in the box: std 0.58
    per dimension, participation ratio and effective rank d_z)."""

    low: np.ndarray
    """(d_z,) smallest value per dimension."""
    high: np.ndarray
    """(d_z,) largest value per dimension."""
    std: np.ndarray
    """(d_z,) standard deviation per dimension."""
    explained_variance: np.ndarray
    """(d_z,) the covariance's eigenvalues as shares of their sum, largest first (PCA)."""
    participation_ratio: float
    """:func:`participation_ratio` of the covariance: how many directions the data uses."""
    effective_rank: float
    """:func:`effective_rank` of the covariance."""

    def components_for(self, fraction: float) -> int:
        """The fewest principal components that explain ``fraction`` of the variance."""
        from latent_gym.decoders.basis import components_for

        return components_for(self.explained_variance, fraction)


def latent_spread(units: np.ndarray) -> LatentSpread:
    """The :class:`LatentSpread` of unit-box latents ``units`` (N, d_z)."""
    units = np.asarray(units, dtype=np.float64)
    eigenvalues = covariance_spectrum(units)
    total = float(np.sum(eigenvalues))
    return LatentSpread(
        low=units.min(0),
        high=units.max(0),
        std=units.std(0),
        explained_variance=eigenvalues / total if total > 0 else eigenvalues,
        participation_ratio=participation_ratio(eigenvalues),
        effective_rank=effective_rank(eigenvalues),
    )


# ------------------------------------------------------------------------------ exploration steps
@dataclass(frozen=True)
class StepEffect:
    """What Gaussian steps of std ``sigma`` around points of a ``[-1, 1]`` box do to the physical action."""

    sigma: float
    """Std of the steps (per coordinate of the box)."""
    displacement: np.ndarray
    """(M, d_a) ``a(clip(x + eps)) - a(x)``, both actions clipped to the physical bounds (what the env gets)."""
    input_clip_fraction: float
    """Share of the coordinates of ``x + eps`` outside ``[-1, 1]``: clipped, so lost to exploration."""
    clipped_step_fraction: float
    """Share of the steps with at least one coordinate clipped."""
    action_saturation_fraction: float
    """Share of the stepped actions' coordinates that ``act`` put outside the physical bounds (then clipped)."""
    sign_flip_fraction: np.ndarray
    """(d_a,) share of the steps that change the sign of each action dimension (a binary gripper opens or closes)."""

    @property
    def norms(self) -> np.ndarray:
        """(M,) ``||displacement||`` per step."""
        return np.linalg.norm(self.displacement, axis=1)

    @property
    def per_dim_rms(self) -> np.ndarray:
        """(d_a,) root mean square displacement per action dimension."""
        return np.sqrt(np.mean(self.displacement**2, axis=0))

    @property
    def participation_ratio(self) -> float:
        """How many physical directions the steps move along (d_a for isotropic unclipped steps)."""
        return participation_ratio(covariance_spectrum(self.displacement))


def step_effect(
    act: Callable[[np.ndarray], np.ndarray],
    origins: np.ndarray,
    sigma: float,
    samples: int,
    rng: np.random.Generator,
    action_low: np.ndarray,
    action_high: np.ndarray,
) -> StepEffect:
    """Take ``samples`` Gaussian steps of std ``sigma`` from every origin (N, d) in ``[-1, 1]^d``,
    clip them to the box as the wrappers and SB3 do, and compare ``act`` of each stepped point with
    ``act`` of its origin. ``act`` maps box points (B, d) to raw physical actions (B, d_a): a
    decoder's ``decode`` for a latent box, the identity for the physical one; both actions are then
    clipped to ``[action_low, action_high]``."""
    if sigma <= 0 or not np.isfinite(sigma):
        raise ValueError(f"sigma must be positive and finite, got {sigma!r}")
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples!r}")
    origins = np.asarray(origins, dtype=np.float32)
    low, high = np.asarray(action_low, dtype=np.float32), np.asarray(action_high, dtype=np.float32)
    start = np.clip(act(origins), low, high)
    stepped_inputs = np.repeat(origins, samples, axis=0) + rng.normal(0.0, sigma, (len(origins) * samples, origins.shape[1]))
    outside = np.abs(stepped_inputs) > 1.0
    raw = np.asarray(act(np.clip(stepped_inputs, -1.0, 1.0).astype(np.float32)))
    stepped = np.clip(raw, low, high)
    reference = np.repeat(start, samples, axis=0)
    return StepEffect(
        sigma=float(sigma),
        displacement=stepped - reference,
        input_clip_fraction=float(outside.mean()),
        clipped_step_fraction=float(outside.any(axis=1).mean()),
        action_saturation_fraction=float(((raw < low) | (raw > high)).mean()),
        sign_flip_fraction=np.mean((stepped > 0) != (reference > 0), axis=0),
    )


# ------------------------------------------------------------------------------ reach
def bin_coverage(actions: np.ndarray, low: np.ndarray, high: np.ndarray, bins: int = 20) -> np.ndarray:
    """(d_a,) share of ``bins`` equal bins of ``[low_i, high_i]`` that hold at least one of ``actions``
    (N, d_a) in dimension i: 1 when the set reaches every part of that interval."""
    actions = np.asarray(actions, dtype=np.float64)
    low, high = np.broadcast_to(low, actions.shape[1:]), np.broadcast_to(high, actions.shape[1:])
    if bins < 1 or np.any(high <= low):
        raise ValueError(f"need bins >= 1 and high > low in every dimension, got bins={bins!r}, low={low}, high={high}")
    shares = []
    for column, lo, hi in zip(actions.T, low, high):
        inside = column[(column >= lo) & (column <= hi)]
        index = np.minimum(((inside - lo) / (hi - lo) * bins).astype(int), bins - 1)  # hi falls in the last bin
        shares.append(np.unique(index).size / bins)
    return np.array(shares)


def nearest_distances(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(Nq,) Euclidean distance from each of ``queries`` to the nearest of ``points``."""
    from scipy.spatial import cKDTree

    return cKDTree(np.asarray(points, dtype=np.float64)).query(np.asarray(queries, dtype=np.float64))[0]


def neighbour_spacing(points: np.ndarray) -> np.ndarray:
    """(N,) distance from each of ``points`` to the nearest other one: the data's own spacing, the
    yardstick for how far :func:`nearest_distances` of other queries lie from the data."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    return cKDTree(points).query(points, k=2)[0][:, 1]
