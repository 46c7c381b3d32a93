"""The paper's normalized reconstruction metrics, SSIM gain and MSE gain, per transition.

Both compare the FDM's prediction of o_t+1 with the trivial prediction "o_t+1 = o_t":

    SSIM gain = [SSIM(o_t+1, pred) - SSIM(o_t, o_t+1)] / [1 - SSIM(o_t, o_t+1)]
    MSE gain  = [MSE(o_t, o_t+1) - MSE(o_t+1, pred)] / MSE(o_t, o_t+1)

1 means a perfect prediction, 0 means no better than copying o_t. Where o_t equals o_t+1 both
denominators vanish: those samples are NaN, so callers can count and exclude them
(:func:`summarize_gains`).

Aggregating over pairs. The per-pair ratio has a denominator, the error of the copy baseline
(1 - SSIM(o_t, o_t+1), or MSE(o_t, o_t+1)), that a near-static pair brings close to zero: one
pixel one grey level off gives MSE(o_t, o_t+1) ~ 1e-9, and an FDM that is off by ~0.003 per
pixel then gets an MSE gain of about -7000 on that pair alone, which swamps the mean of any
table the pair lands in. The **pooled** gain, sum of numerators over sum of denominators (the
copy-error-weighted mean of the per-pair gains), weighs each pair by how much there was to
predict and stays sane. Every aggregate here reports the pooled gain first (it is the
``ssim_gain`` / ``mse_gain`` of the tables) and the per-pair mean and median beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import torch

from latent_gym.metrics._images import as_batch, is_uint8, to_output
from latent_gym.metrics.ssim import ssim_of_tensors


def _unit_scale(images, name: str) -> tuple[torch.Tensor, bool]:
    """Images on the [0, 1] scale as float64 (B, 3, H, W): uint8 is divided by 255."""
    tensor, single = as_batch(images, name)
    return (tensor / 255.0 if is_uint8(images) else tensor), single


def _check_triplet(obs, next_obs, pred_next_obs):
    current, single = _unit_scale(obs, "obs")
    target, _ = _unit_scale(next_obs, "next_obs")
    prediction, _ = _unit_scale(pred_next_obs, "pred_next_obs")
    if not current.shape == target.shape == prediction.shape:
        raise ValueError(
            "obs, next_obs and pred_next_obs must have the same shape, got "
            f"{tuple(current.shape)}, {tuple(target.shape)} and {tuple(prediction.shape)} (as B, C, H, W)"
        )
    prediction = prediction.to(current.device)
    target = target.to(current.device)
    return current, target, prediction, single


def identical_frames(obs, next_obs):
    """(B,) bool: True where o_t and o_t+1 are equal pixel for pixel (the gains are undefined)."""
    current, single = _unit_scale(obs, "obs")
    target, _ = _unit_scale(next_obs, "next_obs")
    if current.shape != target.shape:
        raise ValueError(f"obs and next_obs must have the same shape, got {tuple(current.shape)} and {tuple(target.shape)}")
    same = (current == target.to(current.device)).flatten(1).all(dim=1)
    return to_output(same, obs, single)


def mse(x, y):
    """Per-sample mean squared error on the [0, 1] pixel scale (uint8 is divided by 255)."""
    xt, single = _unit_scale(x, "x")
    yt, _ = _unit_scale(y, "y")
    if xt.shape != yt.shape:
        raise ValueError(f"x and y must have the same shape, got {tuple(xt.shape)} and {tuple(yt.shape)}")
    values = ((xt - yt.to(xt.device)) ** 2).mean(dim=(1, 2, 3))
    return to_output(values, x, single)


def ssim_gain(obs, next_obs, pred_next_obs):
    """Per-sample SSIM gain of ``pred_next_obs`` over copying ``obs``; NaN where obs == next_obs.

    Images: uint8 or float in [0, 1], numpy or torch, (B, H, W, 3); SSIM uses data range 1 on
    the [0, 1] scale (the same value as data range 255 on raw uint8).
    """
    current, target, prediction, single = _check_triplet(obs, next_obs, pred_next_obs)
    gains, _ = _ssim_terms(current, target, prediction, _same_frames(current, target))
    return to_output(gains, obs, single)


def mse_gain(obs, next_obs, pred_next_obs):
    """Per-sample MSE gain of ``pred_next_obs`` over copying ``obs``; NaN where obs == next_obs."""
    current, target, prediction, single = _check_triplet(obs, next_obs, pred_next_obs)
    gains, _ = _mse_terms(current, target, prediction, _same_frames(current, target))
    return to_output(gains, obs, single)


class PairGains(NamedTuple):
    """Per-pair SSIM and MSE gains with the denominators of their formulas.

    The denominators are the copy baseline's errors, ``1 - SSIM(o_t, o_t+1)`` and
    ``MSE(o_t, o_t+1)``; :func:`summarize_gains` weighs by them to pool the gains.
    """

    ssim_gain: torch.Tensor | np.ndarray
    """(B,) SSIM gains, NaN where o_t == o_t+1."""
    mse_gain: torch.Tensor | np.ndarray
    """(B,) MSE gains, NaN where o_t == o_t+1."""
    ssim_copy_error: torch.Tensor | np.ndarray
    """(B,) 1 - SSIM(o_t, o_t+1), the SSIM gain's denominator."""
    mse_copy_error: torch.Tensor | np.ndarray
    """(B,) MSE(o_t, o_t+1), the MSE gain's denominator."""


def ssim_and_mse_gains(obs, next_obs, pred_next_obs) -> PairGains:
    """Both gains and their denominators for the same inputs as :func:`ssim_gain`, converted
    and checked once (numpy in -> numpy out, torch in -> torch out)."""
    current, target, prediction, single = _check_triplet(obs, next_obs, pred_next_obs)
    return PairGains(*(to_output(values, obs, single) for values in gains_of_unit_tensors(current, target, prediction)))


def gains_of_unit_tensors(current: torch.Tensor, target: torch.Tensor, prediction: torch.Tensor) -> PairGains:
    """:class:`PairGains` of float64 (B, 3, H, W) batches on the [0, 1] scale that share a
    device, already checked: the env-loop path, which skips the conversions of the public
    functions and tests o_t == o_t+1 once for both gains."""
    same = _same_frames(current, target)
    ssim_values, ssim_scale = _ssim_terms(current, target, prediction, same)
    mse_values, mse_scale = _mse_terms(current, target, prediction, same)
    return PairGains(ssim_values, mse_values, ssim_scale, mse_scale)


def _same_frames(current: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return (current == target).flatten(1).all(dim=1)


def _normalized(improvement: torch.Tensor, scale: torch.Tensor, same: torch.Tensor) -> torch.Tensor:
    """improvement / scale, NaN where the frames are identical (there scale is 0)."""
    return torch.where(
        same, torch.full_like(improvement, float("nan")), improvement / torch.where(same, torch.ones_like(scale), scale)
    )


def _ssim_terms(current, target, prediction, same):
    """(SSIM gains, their denominators 1 - SSIM(o_t, o_t+1))."""
    # Both SSIMs in one batched pass: (o_t, o_t+1) and (o_t+1, prediction).
    both = ssim_of_tensors(torch.cat([current, target]), torch.cat([target, prediction]), data_range=1.0)
    baseline, predicted = both.split(len(current))
    return _normalized(predicted - baseline, 1.0 - baseline, same), 1.0 - baseline


def _mse_terms(current, target, prediction, same):
    """(MSE gains, their denominators MSE(o_t, o_t+1))."""
    baseline = ((current - target) ** 2).mean(dim=(1, 2, 3))
    predicted = ((target - prediction) ** 2).mean(dim=(1, 2, 3))
    return _normalized(baseline - predicted, baseline, same), baseline


@dataclass(frozen=True)
class GainSummary:
    """Aggregates of per-transition gains with the undefined (NaN) transitions left out.

    ``pooled`` is the figure to lead with: a pair's share in it is its share of the copy
    baseline's error, so a near-static pair (a denominator near 0) cannot swamp it, as it can
    swamp ``mean``. ``median`` is robust to such a pair too, but ignores how much each pair moved.
    """

    pooled: float
    """Sum of the formula's numerators over the sum of its denominators (the copy-error-weighted
    mean of the gains); NaN when none could be scored or no copy errors were given."""
    mean: float
    """Mean of the per-pair gains over the scored transitions; NaN when none could be scored."""
    median: float
    """Median of the per-pair gains; NaN when none could be scored."""
    std: float
    """Population standard deviation of the per-pair gains; NaN when none."""
    scored: int
    """Transitions that entered the aggregates."""
    excluded: int
    """Transitions left out because o_t equalled o_t+1 (NaN gain)."""

    def as_dict(self) -> dict:
        return asdict(self)


def _flat(values) -> np.ndarray:
    return np.asarray(values.detach().cpu() if isinstance(values, torch.Tensor) else values, dtype=np.float64).ravel()


def summarize_gains(values, copy_errors=None) -> GainSummary:
    """Pooled, mean, median and spread of per-transition gains, counting and excluding the NaN
    ones.

    Args:
        values: per-pair gains (NaN where o_t == o_t+1).
        copy_errors: the same pairs' denominators (``PairGains.ssim_copy_error`` or
            ``mse_copy_error``); the pooled gain is ``sum(gain * copy_error) / sum(copy_error)``
            over the scored pairs, i.e. the formula's summed numerators over its summed
            denominators. Without them ``pooled`` is NaN.
    """
    array = _flat(values)
    if np.isinf(array).any():
        raise ValueError("gains contain infinite values; undefined transitions must be NaN")
    defined = ~np.isnan(array)
    excluded = int(array.size - defined.sum())
    if not defined.any():
        nan = float("nan")
        return GainSummary(pooled=nan, mean=nan, median=nan, std=nan, scored=0, excluded=excluded)
    gains = array[defined]
    pooled = float("nan")
    if copy_errors is not None:
        weights = _flat(copy_errors)
        if weights.shape != array.shape:
            raise ValueError(f"copy_errors must pair up with the gains: {weights.size} values for {array.size} gains")
        weights = weights[defined]
        if not np.isfinite(weights).all():
            raise ValueError("copy_errors must be finite (they are the gains' denominators)")
        total = weights.sum()
        pooled = float((gains * weights).sum() / total) if total > 0 else float("nan")
    return GainSummary(
        pooled=pooled,
        mean=float(gains.mean()),
        median=float(np.median(gains)),
        std=float(gains.std()),
        scored=int(gains.size),
        excluded=excluded,
    )


GAIN_STATISTICS = ("", "_mean", "_median", "_std")
"""Suffixes of the keys :func:`gain_aggregates` gives per gain: "" is the pooled gain (what the
tables lead with), then the per-pair mean, median and standard deviation."""
GAIN_KEYS = tuple(name + suffix for name in ("ssim_gain", "mse_gain") for suffix in GAIN_STATISTICS)


def gain_aggregates(gains: PairGains) -> dict[str, float | int]:
    """The aggregates every report of the gains carries, from one set of :class:`PairGains`:
    ``ssim_gain`` and ``mse_gain`` (pooled), ``ssim_gain_mean``, ``ssim_gain_median``,
    ``ssim_gain_std`` (and the same for MSE) over the scored pairs, plus ``scored`` and
    ``excluded`` (pairs with o_t == o_t+1; both gains are undefined at the same pairs)."""
    result: dict[str, float | int] = {}
    for name, values, copy_errors in (
        ("ssim_gain", gains.ssim_gain, gains.ssim_copy_error),
        ("mse_gain", gains.mse_gain, gains.mse_copy_error),
    ):
        summary = summarize_gains(values, copy_errors)
        for suffix, value in zip(GAIN_STATISTICS, (summary.pooled, summary.mean, summary.median, summary.std)):
            result[name + suffix] = value
    result.update(scored=summary.scored, excluded=summary.excluded)
    return result


def pooled_gain_interval(values, copy_errors, sampled_fraction: float, z: float = 1.96) -> tuple[float, float]:
    """Interval (``z`` = 1.96: 95%) of a pooled gain measured on a random ``sampled_fraction`` of
    the transitions, for the pooled gain of them all.

    The pooled gain is a ratio estimator, sum(gain * copy_error) / sum(copy_error); its variance
    under simple random sampling is (1 - f) / (n * mean(copy_error)^2) times the sample variance
    of the residuals gain * copy_error - pooled * copy_error (first-order, Cochran's ratio
    estimator). NaN bounds with fewer than 2 scored pairs; the point itself with f = 1.
    """
    gains, weights = _flat(values), _flat(copy_errors)
    defined = ~np.isnan(gains)
    gains, weights = gains[defined], weights[defined]
    if gains.size < 2 or weights.sum() <= 0:
        return float("nan"), float("nan")
    pooled = float((gains * weights).sum() / weights.sum())
    residuals = gains * weights - pooled * weights
    variance = (1.0 - sampled_fraction) / (gains.size * weights.mean() ** 2) * residuals.var(ddof=1)
    half = z * float(np.sqrt(max(variance, 0.0)))
    return pooled - half, pooled + half
