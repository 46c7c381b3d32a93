"""The one path from frame pairs to latent actions and their gains: IDM, FDM, SSIM/MSE gains.

Every caller scores transitions through :func:`score_transitions`: the wrappers (a batch of the
sub-envs that stepped, or of an episode's buffered steps), checkpoint scoring (through
:func:`latent_gym.metrics.proxy_metrics`), annotation and decoder fitting (latents only).

latent_gym's own models are handed the uint8 frames as a tensor on their device once; their
prediction and the gains stay there and only latents and (B,) gains come back, so a LAM loaded
on a GPU scores on the GPU. Any other LAM gets the protocol's numpy uint8 frames.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from latent_gym.frames import frames_to_tensor, resize_frames
from latent_gym.lam.model import LatentActionModelModule
from latent_gym.metrics.gains import PairGains, gains_of_unit_tensors


@dataclass
class TransitionBatch:
    """IDM/FDM results for a batch of transitions (o_t, o_t+1)."""

    latents: np.ndarray
    """(B, d_z) float32 latent actions z_t = IDM(o_t, o_t+1)."""
    gains: PairGains | None = None
    """(B,) float64 SSIM and MSE gains (NaN where o_t == o_t+1) and their denominators, the
    copy baseline's errors (None when not scored)."""


def _model_inputs(lam, frames: np.ndarray):
    if not isinstance(lam, LatentActionModelModule):
        return frames
    return torch.from_numpy(np.ascontiguousarray(frames)).to(lam.device)


def _unit_float64(frames, device: torch.device) -> torch.Tensor:
    """uint8 frames (numpy or torch (B, H, W, 3)) as float64 (B, 3, H, W) in [0, 1] on ``device``."""
    return frames_to_tensor(frames, device, dtype=torch.float64).contiguous()


def _checked_prediction(predicted, current: torch.Tensor, device: torch.device) -> torch.Tensor:
    """The FDM's output (numpy (B, H, W, 3), torch (B, 3, H, W) in [0, 1], or uint8) as float64
    (B, 3, H, W), refused by name where it is not a finite batch of frames like ``current`` (a NaN
    gain would pass for an identical frame)."""
    if torch.as_tensor(predicted).ndim != 4:
        raise ValueError(
            f"the LAM's predict() returned an array of shape {tuple(np.shape(predicted))}, expected a batch of frames"
        )
    prediction = torch.as_tensor(predicted)
    is_uint8 = prediction.dtype == torch.uint8
    if is_uint8 or isinstance(predicted, np.ndarray):  # channels last
        prediction = prediction.permute(0, 3, 1, 2)
    prediction = prediction.to(device=device, dtype=torch.float64)
    prediction = (prediction / 255.0 if is_uint8 else prediction).contiguous()
    if prediction.shape != current.shape:
        raise ValueError(
            f"the LAM's predict() returned frames of shape {tuple(prediction.shape)} (as B, C, H, W), "
            f"expected {tuple(current.shape)}"
        )
    if not torch.isfinite(prediction).all():
        raise ValueError("the LAM's predict() returned NaN or infinite pixels")
    return prediction


def _checked_latents(output, count: int, latent_dim: int) -> np.ndarray:
    latents = np.asarray(torch.as_tensor(output).detach().cpu(), dtype=np.float32)
    if latents.shape != (count, latent_dim):
        raise ValueError(f"the LAM's encode() returned latents of shape {latents.shape}, expected {(count, latent_dim)}")
    if not np.isfinite(latents).all():
        raise ValueError("the LAM's encode() returned NaN or infinite latent actions")
    return latents


def _score_batch(
    lam, obs_frames: np.ndarray, next_frames: np.ndarray, predict: bool, latents: np.ndarray | None
) -> TransitionBatch:
    size = int(lam.image_size)
    obs_input = _model_inputs(lam, resize_frames(obs_frames, size, "obs"))
    next_input = _model_inputs(lam, resize_frames(next_frames, size, "next_obs"))
    with torch.no_grad():
        output = lam.encode(obs_input, next_input) if latents is None else latents
        latents = _checked_latents(output, len(obs_frames), int(lam.latent_dim))
        if not predict:
            return TransitionBatch(latents=latents)
        on_device = isinstance(obs_input, torch.Tensor)
        device = obs_input.device if on_device else torch.device("cpu")
        # The FDM reads the checked latents (on the model's device for latent_gym's models).
        predicted = lam.predict(obs_input, torch.from_numpy(latents).to(device) if on_device else latents)
        current, target = _unit_float64(obs_input, device), _unit_float64(next_input, device)
        gains = gains_of_unit_tensors(current, target, _checked_prediction(predicted, current, device))
    return TransitionBatch(latents=latents, gains=PairGains(*(values.cpu().numpy() for values in gains)))


def score_transitions(
    lam,
    obs_frames: np.ndarray,
    next_frames: np.ndarray,
    predict: bool = True,
    latents: np.ndarray | None = None,
    batch_size: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> TransitionBatch:
    """Latent actions of (N, H, W, 3) uint8 frame pairs and, with ``predict``, the gains of the
    FDM's prediction of o_t+1 from (o_t, z_t).

    Frames are brought to the LAM's image size first. ``latents`` given (e.g. from an annotator
    that already ran this IDM) skip the IDM. ``batch_size`` splits the work (None: one batch);
    ``progress`` is called with the number of pairs done after each batch.
    """
    count = len(obs_frames)
    if len(next_frames) != count or (latents is not None and len(latents) != count):
        raise ValueError(f"obs ({count}), next_obs ({len(next_frames)}) and latents must hold as many transitions")
    step = count if not batch_size else int(batch_size)
    parts = []
    for start in range(0, count, max(step, 1)):
        part = slice(start, min(start + step, count))
        parts.append(_score_batch(lam, obs_frames[part], next_frames[part], predict, None if latents is None else latents[part]))
        if progress:
            progress(part.stop - part.start)
    if not parts:
        empty = PairGains(*(np.zeros(0) for _ in PairGains._fields)) if predict else None
        return TransitionBatch(latents=np.zeros((0, int(lam.latent_dim)), np.float32), gains=empty)
    if len(parts) == 1:
        return parts[0]
    gains = PairGains(*(np.concatenate(values) for values in zip(*(p.gains for p in parts)))) if predict else None
    return TransitionBatch(latents=np.concatenate([p.latents for p in parts]), gains=gains)
