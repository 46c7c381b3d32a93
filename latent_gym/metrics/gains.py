"""The paper's normalized reconstruction metrics, SSIM gain and MSE gain, per transition.

Both compare the FDM's prediction of o_t+1 with the trivial prediction "o_t+1 = o_t":

    SSIM gain = [SSIM(o_t+1, pred) - SSIM(o_t, o_t+1)] / [1 - SSIM(o_t, o_t+1)]
    MSE gain  = [MSE(o_t, o_t+1) - MSE(o_t+1, pred)] / MSE(o_t, o_t+1)

1 means a perfect prediction, 0 means no better than copying o_t. Where o_t equals o_t+1 both
denominators vanish: those samples are NaN, so callers can count and exclude them
(:func:`summarize_gains`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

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
    return to_output(_ssim_gain(current, target, prediction, _same_frames(current, target)), obs, single)


def mse_gain(obs, next_obs, pred_next_obs):
    """Per-sample MSE gain of ``pred_next_obs`` over copying ``obs``; NaN where obs == next_obs."""
    current, target, prediction, single = _check_triplet(obs, next_obs, pred_next_obs)
    return to_output(_mse_gain(current, target, prediction, _same_frames(current, target)), obs, single)


def ssim_and_mse_gains(obs, next_obs, pred_next_obs):
    """(SSIM gains, MSE gains) of the same inputs as :func:`ssim_gain`, converted and checked
    once for both."""
    current, target, prediction, single = _check_triplet(obs, next_obs, pred_next_obs)
    ssim_values, mse_values = gains_of_unit_tensors(current, target, prediction)
    return to_output(ssim_values, obs, single), to_output(mse_values, obs, single)


def gains_of_unit_tensors(current: torch.Tensor, target: torch.Tensor, prediction: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(SSIM gains, MSE gains) of float64 (B, 3, H, W) batches on the [0, 1] scale that share a
    device, already checked: the env-loop path, which skips the conversions of the public
    functions and tests o_t == o_t+1 once for both gains."""
    same = _same_frames(current, target)
    return _ssim_gain(current, target, prediction, same), _mse_gain(current, target, prediction, same)


def _same_frames(current: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return (current == target).flatten(1).all(dim=1)


def _normalized(improvement: torch.Tensor, scale: torch.Tensor, same: torch.Tensor) -> torch.Tensor:
    """improvement / scale, NaN where the frames are identical (there scale is 0)."""
    return torch.where(same, torch.full_like(improvement, float("nan")), improvement / torch.where(same, torch.ones_like(scale), scale))


def _ssim_gain(current, target, prediction, same):
    # Both SSIMs in one batched pass: (o_t, o_t+1) and (o_t+1, prediction).
    both = ssim_of_tensors(torch.cat([current, target]), torch.cat([target, prediction]), data_range=1.0)
    baseline, predicted = both.split(len(current))
    return _normalized(predicted - baseline, 1.0 - baseline, same)


def _mse_gain(current, target, prediction, same):
    baseline = ((current - target) ** 2).mean(dim=(1, 2, 3))
    predicted = ((target - prediction) ** 2).mean(dim=(1, 2, 3))
    return _normalized(baseline - predicted, baseline, same)


@dataclass(frozen=True)
class GainSummary:
    """Aggregate of per-transition gains with the undefined (NaN) transitions left out."""

    mean: float
    """Mean over the scored transitions; NaN when none could be scored."""
    std: float
    """Population standard deviation over the scored transitions; NaN when none."""
    scored: int
    """Transitions that entered the mean."""
    excluded: int
    """Transitions left out because o_t equalled o_t+1 (NaN gain)."""

    def as_dict(self) -> dict:
        return asdict(self)


def summarize_gains(values) -> GainSummary:
    """Mean and spread of per-transition gains, counting and excluding the NaN ones."""
    array = np.asarray(values.detach().cpu() if isinstance(values, torch.Tensor) else values, dtype=np.float64).ravel()
    if np.isinf(array).any():
        raise ValueError("gains contain infinite values; undefined transitions must be NaN")
    defined = array[~np.isnan(array)]
    excluded = int(array.size - defined.size)
    if defined.size == 0:
        return GainSummary(mean=float("nan"), std=float("nan"), scored=0, excluded=excluded)
    return GainSummary(mean=float(defined.mean()), std=float(defined.std()), scored=int(defined.size), excluded=excluded)
