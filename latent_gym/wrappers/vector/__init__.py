"""Vector-env wrappers of latent_gym, named like their single-env counterparts (as in
``gymnasium.wrappers.vector``): each batches its model calls across the sub-envs."""

from __future__ import annotations

from latent_gym._lazy import lazy_exports

_WRAPPER_MODULES = {
    "AnnotateLatentActions": "annotate_latent_actions",
    "ScoreLatentActions": "score_latent_actions",
    "LatentActionSpace": "latent_action_space",
}

__all__ = sorted(_WRAPPER_MODULES)
__getattr__ = lazy_exports(__name__, _WRAPPER_MODULES)
