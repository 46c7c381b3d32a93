"""Recorded episodes and frame-pair datasets (lossless Minari on disk).

Heavier pieces (torch datasets, collection loops) import on first use.
"""

from __future__ import annotations

from latent_gym._lazy import lazy_exports

# public name -> module under latent_gym.data
_EXPORTS = {
    "FramePairDataset": "frame_pairs",
    "Transitions": "frame_pairs",
    "collate_frame_pairs": "frame_pairs",
    "load_transitions": "frame_pairs",
    "split_episodes": "frame_pairs",
    "load_episodes": "episodes",
    "CollectConfig": "collection",
    "CollectResult": "collection",
    "collect": "collection",
    "Shard": "sharding",
    "merge_recordings": "sharding",
    "has_actions": "action_labels",
    "require_action_free": "action_labels",
    "require_labelled": "action_labels",
    "AnnotateConfig": "annotation",
    "AnnotateResult": "annotation",
    "AnnotatedEpisode": "annotation",
    "annotate": "annotation",
    "load_annotated_episodes": "annotation",
    "read_annotation": "annotation",
}

__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
