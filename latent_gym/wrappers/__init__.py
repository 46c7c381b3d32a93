"""Gymnasium wrappers of latent_gym, grouped by concern (one module each); vector-env versions
of the same names are in :mod:`latent_gym.wrappers.vector`."""

from __future__ import annotations

from latent_gym._lazy import lazy_exports

# wrapper name -> module under latent_gym.wrappers; imported on first use so that importing
# one wrapper does not pull in torch models or dataset writers it does not need.
_WRAPPER_MODULES = {
    "RecordFramePairs": "record_frame_pairs",
    "AnnotateLatentActions": "annotate_latent_actions",
    "ScoreLatentActions": "score_latent_actions",
    "LatentActionSpace": "latent_action_space",
    "HoldAction": "hold_action",
}

__all__ = sorted(_WRAPPER_MODULES)
__getattr__ = lazy_exports(__name__, _WRAPPER_MODULES)
