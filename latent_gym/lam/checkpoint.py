"""Checkpoints: ``model.safetensors`` (weights) + ``config.json`` (LAMConfig and extras).

No pickled code: loading rebuilds the model from the config and fills in the tensors. Frozen
DINOv2 weights are not copied into the checkpoint; they are reloaded from the config's
``dinov2_weights`` path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from latent_gym.atomic_files import write_files_together
from latent_gym.lam.config import LAMConfig
from latent_gym.lam.model import LatentActionModelModule, build

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
FORMAT = "latent_gym.lam"
FORMAT_VERSION = 1


def _kept_state(model: LatentActionModelModule) -> dict[str, torch.Tensor]:
    """The state a checkpoint holds: all of it except frozen DINOv2 weights (loaded from their
    own file)."""
    state = model.state_dict()
    if model.config.effective_feature_encoder == "dinov2":
        state = {key: value for key, value in state.items() if ".features.vit." not in key}
    return state


def _saved_state(model: LatentActionModelModule) -> dict[str, torch.Tensor]:
    # safetensors refuses shared or non-contiguous storage: store independent contiguous copies.
    return {key: value.detach().cpu().clone(memory_format=torch.contiguous_format)
            for key, value in _kept_state(model).items()}


def save(model: LatentActionModelModule, directory, extra: dict[str, Any] | None = None) -> Path:
    """Write the model to ``directory`` (created if needed); ``extra`` (JSON-serializable, e.g.
    the training step or metrics) is stored in config.json. Returns the directory."""
    from safetensors.torch import save_file

    if not isinstance(model, LatentActionModelModule):
        raise TypeError(f"save() needs a latent_gym.lam model, got {type(model).__name__}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    # resolved_components: what "auto" became (e.g. a random-conv stand-in for DINOv2), for readers.
    document = {"format": FORMAT, "format_version": FORMAT_VERSION, "config": model.config.to_dict(),
                "resolved_components": model.resolved_components, "extra": extra or {}}
    try:
        text = json.dumps(document, indent=2, sort_keys=True)
    except TypeError as error:
        raise ValueError(f"extra must be JSON-serializable: {error}") from error
    state = _saved_state(model)
    write_files_together({
        directory / WEIGHTS_FILE: lambda path: save_file(state, str(path), metadata={"format": FORMAT}),
        directory / CONFIG_FILE: lambda path: path.write_text(text),
    })
    return directory


def read_checkpoint_info(directory) -> dict[str, Any]:
    """The parsed config.json of a checkpoint: {"config": {...}, "resolved_components": {...},
    "extra": {...}, ...}."""
    path = Path(directory) / CONFIG_FILE
    if not Path(directory).is_dir():
        raise FileNotFoundError(f"checkpoint directory not found: {directory}")
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {directory} has no {CONFIG_FILE}")
    try:
        document = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not valid JSON: {error}") from error
    if not isinstance(document, dict) or document.get("format") != FORMAT or "config" not in document:
        raise ValueError(f"{path} is not a latent_gym.lam checkpoint config (format {FORMAT!r} with a 'config')")
    if document.get("format_version", 0) > FORMAT_VERSION:
        raise ValueError(f"{path} has format_version {document['format_version']}; this latent_gym reads "
                         f"up to {FORMAT_VERSION}")
    return document


def load(directory, device: str | torch.device = "cpu") -> LatentActionModelModule:
    """Rebuild a saved model in eval mode on ``device``. Its ``checkpoint_extra`` attribute holds
    the ``extra`` dict given to ``save``."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    directory = Path(directory)
    document = read_checkpoint_info(directory)
    try:
        config = LAMConfig.from_dict(document["config"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{directory / CONFIG_FILE}: invalid config: {error}") from error
    weights = directory / WEIGHTS_FILE
    if not weights.is_file():
        raise FileNotFoundError(f"checkpoint {directory} has no {WEIGHTS_FILE}")
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError, RuntimeError) as error:
        raise ValueError(f"{weights} is corrupt or not a safetensors file: {error}") from error
    model = build(config)
    expected = _kept_state(model)
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    mismatched = [f"{key}: saved {tuple(state[key].shape)}, config needs {tuple(expected[key].shape)}"
                  for key in sorted(set(state) & set(expected)) if state[key].shape != expected[key].shape]
    if missing or unexpected or mismatched:
        raise ValueError(f"{weights} does not match {CONFIG_FILE}: missing {missing[:5]}, unexpected "
                         f"{unexpected[:5]}, shape mismatches {mismatched[:5]}")
    model.load_state_dict(state, strict=False)
    model.checkpoint_extra = document.get("extra", {})
    return model.to(device).eval()
