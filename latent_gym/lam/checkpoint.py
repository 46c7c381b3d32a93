"""LAM checkpoints: ``save(model, dir)`` / ``load(dir)``, the shared directory layout of
:mod:`latent_gym.checkpoints` (``config.json`` + ``model.safetensors``).

Frozen DINOv2 weights are not copied into the checkpoint; they are reloaded from the config's
``dinov2_weights`` path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from latent_gym.lam.model import LatentActionModelModule


def save(model: LatentActionModelModule, directory, extra: dict[str, Any] | None = None) -> Path:
    """Write the model to ``directory`` (created if needed); ``extra`` (JSON-serializable, e.g.
    the training step or metrics) is stored in config.json. Returns the directory."""
    if not isinstance(model, LatentActionModelModule):
        raise TypeError(f"save() needs a latent_gym.lam model, got {type(model).__name__}")
    return model.save(directory, extra)


def read_checkpoint_info(directory) -> dict[str, Any]:
    """The parsed config.json of a checkpoint: {"config": {...}, "resolved_components": {...},
    "extra": {...}, ...}."""
    return LatentActionModelModule.read_checkpoint_info(directory)


def load(directory, device: str | torch.device = "cpu") -> LatentActionModelModule:
    """Rebuild a saved model in eval mode on ``device``. Its ``checkpoint_extra`` attribute holds
    the ``extra`` dict given to ``save``."""
    return LatentActionModelModule.load(directory, device)
