"""Scoring a LAM's latent actions: the paper's proxy metrics, from frame pairs to checkpoints.

- :mod:`~latent_gym.scoring.transitions`: :func:`score_transitions`, the one path from frame
  pairs to latent actions and their SSIM/MSE gains (wrappers, annotation, decoders, probes);
- :mod:`~latent_gym.scoring.proxies`: :func:`score_checkpoints`, the proxy metrics (probes and gains) of LAM
  checkpoints on a recording (``latent-gym score``, the study's score stage, the demo).

Names import on first use: the wrappers score transitions while checkpoint scoring reads
recordings made through the wrappers, and neither should load the other.
"""

from __future__ import annotations

from latent_gym._lazy import lazy_exports

# public name -> module under latent_gym.scoring
_EXPORTS = {
    "TransitionBatch": "transitions",
    "score_transitions": "transitions",
    "ScoreConfig": "proxies",
    "ScoreSettings": "proxies",
    "score_checkpoints": "proxies",
}

__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
