"""Latent-action quality metrics: SSIM, SSIM/MSE gain, action probes, correlation helpers.

Images are numpy or torch batches (B, H, W, 3), uint8 or float in [0, 1]; results are one
value per sample, NaN where a gain is undefined (o_t == o_t+1). Aggregates lead with the pooled
gain (summed numerators over summed denominators) and give the per-pair mean and median beside
it: see :mod:`latent_gym.metrics.gains` for why.
"""

from latent_gym.metrics.composite import composite_score
from latent_gym.metrics.correlation import average_ranks, pearson, spearman
from latent_gym.metrics.gains import (
    GAIN_KEYS,
    GainSummary,
    PairGains,
    gain_aggregates,
    identical_frames,
    mse,
    mse_gain,
    ssim_and_mse_gains,
    ssim_gain,
    summarize_gains,
)
from latent_gym.metrics.probes import PROBE_KINDS, build_probe, fit_probe, fit_probes
from latent_gym.metrics.proxy import lam_components, markdown_table, proxy_metrics
from latent_gym.metrics.ssim import ssim

__all__ = [
    "GAIN_KEYS",
    "GainSummary",
    "PairGains",
    "PROBE_KINDS",
    "average_ranks",
    "build_probe",
    "composite_score",
    "fit_probe",
    "fit_probes",
    "gain_aggregates",
    "identical_frames",
    "lam_components",
    "markdown_table",
    "mse",
    "mse_gain",
    "pearson",
    "proxy_metrics",
    "spearman",
    "ssim",
    "ssim_and_mse_gains",
    "ssim_gain",
    "summarize_gains",
]
