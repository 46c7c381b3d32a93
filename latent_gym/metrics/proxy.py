"""The paper's four proxy metrics of a LAM on recorded transitions, and their Markdown table.

Probes are fitted on the latents of the training transitions and reported on the held-out
ones; SSIM gain and MSE gain are averaged over the held-out transitions whose frames differ.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch

from latent_gym.metrics.composite import composite_score
from latent_gym.metrics._images import resize_frames
from latent_gym.metrics.gains import ssim_and_mse_gains, summarize_gains
from latent_gym.metrics.probes import fit_probes

METRIC_COLUMNS = (
    ("linear_probe", "Linear probe ↓"),
    ("mlp_probe", "MLP probe ↓"),
    ("ssim_gain", "SSIM gain ↑"),
    ("mse_gain", "MSE gain ↑"),
    ("composite", "Composite ↑"),
)


def _batches(count: int, batch_size: int):
    for start in range(0, count, batch_size):
        yield slice(start, min(start + batch_size, count))


def encode_transitions(lam, obs: np.ndarray, next_obs: np.ndarray, batch_size: int = 64, progress: Callable | None = None) -> np.ndarray:
    """(N, d_z) latents of (N, H, W, 3) uint8 frame pairs, resized to the LAM's image size."""
    size = int(lam.image_size)
    latents = []
    for part in _batches(len(obs), batch_size):
        with torch.no_grad():
            latents.append(np.asarray(lam.encode(resize_frames(obs[part], size), resize_frames(next_obs[part], size)), dtype=np.float32))
        if progress:
            progress(part.stop - part.start)
    return np.concatenate(latents) if latents else np.zeros((0, int(lam.latent_dim)), np.float32)


def gains_of_transitions(lam, obs: np.ndarray, next_obs: np.ndarray, latents: np.ndarray, batch_size: int = 64, progress: Callable | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-transition (SSIM gain, MSE gain) of the LAM's FDM prediction; NaN where o_t == o_t+1."""
    size = int(lam.image_size)
    ssim_values, mse_values = [], []
    for part in _batches(len(obs), batch_size):
        current, following = resize_frames(obs[part], size), resize_frames(next_obs[part], size)
        with torch.no_grad():
            predicted = np.asarray(lam.predict(current, latents[part]))
        ssim_part, mse_part = ssim_and_mse_gains(current, following, predicted)
        ssim_values.append(ssim_part)
        mse_values.append(mse_part)
        if progress:
            progress(part.stop - part.start)
    return np.concatenate(ssim_values), np.concatenate(mse_values)


def proxy_metrics(lam, train, val, batch_size: int = 64, seed: int = 0, progress: Callable | None = None) -> dict:
    """Linear probe, MLP probe, SSIM gain, MSE gain and their composite for one LAM.

    Args:
        lam: a latent action model; one without an FDM (``can_predict`` False) gets probes only
            (gains and composite are None).
        train, val: transitions with ``obs``, ``actions``, ``next_obs`` arrays (e.g.
            :class:`latent_gym.data.Transitions` of the train and held-out episodes).
        progress: called with the number of transitions processed after every batch.
    """
    for name, part in (("train", train), ("val", val)):
        if len(part.obs) < 1:
            raise ValueError(f"the {name} transitions are empty: record more episodes")
    train_latents = encode_transitions(lam, train.obs, train.next_obs, batch_size, progress)
    val_latents = encode_transitions(lam, val.obs, val.next_obs, batch_size, progress)
    result: dict = dict(fit_probes(train_latents, train.actions, val_latents, val.actions, seed=seed))
    result.update(train_pairs=int(len(train.obs)), val_pairs=int(len(val.obs)))
    if not getattr(lam, "can_predict", False):
        result.update(ssim_gain=None, mse_gain=None, composite=None, identical_frame_pairs=None)
        return result
    ssim_values, mse_values = gains_of_transitions(lam, val.obs, val.next_obs, val_latents, batch_size, progress)
    ssim_summary, mse_summary = summarize_gains(ssim_values), summarize_gains(mse_values)
    result.update(ssim_gain=ssim_summary.mean, mse_gain=mse_summary.mean, identical_frame_pairs=ssim_summary.excluded)
    result["composite"] = composite_score(result["ssim_gain"], result["mse_gain"], result["mlp_probe"], result["linear_probe"])
    return result


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.4f}"


def markdown_table(results: dict[str, dict]) -> str:
    """One row per checkpoint (name -> proxy_metrics result), the paper's four metrics + composite."""
    header = "| Checkpoint | " + " | ".join(title for _, title in METRIC_COLUMNS) + " | Held-out pairs (identical) |"
    rule = "|" + "---|" * (len(METRIC_COLUMNS) + 2)
    rows = [header, rule]
    for name, result in results.items():
        cells = [_cell(result.get(key)) for key, _ in METRIC_COLUMNS]
        identical = result.get("identical_frame_pairs")
        pairs = f"{result.get('val_pairs', 'n/a')} ({'n/a' if identical is None else identical})"
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {pairs} |")
    return "\n".join(rows)
