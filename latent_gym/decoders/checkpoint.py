"""Decoder checkpoints: weights as safetensors, config and fit report as JSON beside them.

``save_decoder(decoder, "out/decoder.safetensors")`` writes ``out/decoder.safetensors`` and
``out/decoder.json``; :func:`load_decoder` accepts either path (or the shared stem).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from latent_gym.atomic_files import write_files_together
from latent_gym.decoders.config import DecoderConfig
from latent_gym.decoders.modeling import LatentActionDecoder

CHECKPOINT_FORMAT = "latent_gym.decoder"
CHECKPOINT_VERSION = 1


def checkpoint_paths(path: str | Path) -> tuple[Path, Path]:
    """(weights file, JSON file) of a decoder checkpoint named by either file or their stem."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".safetensors", ".json") else path
    return stem.with_name(stem.name + ".safetensors"), stem.with_name(stem.name + ".json")


def save_decoder(decoder: LatentActionDecoder, path: str | Path, report: dict[str, Any] | None = None) -> Path:
    """Write the decoder's weights and its config plus ``report`` (fit metrics); returns the weights path."""
    from safetensors.torch import save_file

    weights_path, json_path = checkpoint_paths(path)
    tensors = {name: tensor.detach().cpu().contiguous() for name, tensor in decoder.state_dict().items()}
    document = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": decoder.config.to_dict(),
        "report": report if report is not None else getattr(decoder, "report", {}),
    }
    try:
        text = json.dumps(document, indent=2) + "\n"
    except TypeError as error:
        raise ValueError(f"the decoder report must be JSON-serializable: {error}") from error
    # Both files or neither: a save that fails halfway leaves no weights without their config.
    write_files_together({
        weights_path: lambda staged: save_file(tensors, str(staged)),
        json_path: lambda staged: staged.write_text(text),
    })
    decoder.report = document["report"]
    return weights_path


def read_decoder_json(path: str | Path) -> dict[str, Any]:
    """The JSON document of a decoder checkpoint (config and fit report), validated."""
    _, json_path = checkpoint_paths(path)
    if not json_path.is_file():
        raise FileNotFoundError(f"decoder checkpoint {str(path)!r}: no config file {str(json_path)!r}")
    try:
        document = json.loads(json_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"decoder config {str(json_path)!r} is not valid JSON: {error}") from error
    if not isinstance(document, dict) or document.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{str(json_path)!r} is not a latent_gym decoder config (format {CHECKPOINT_FORMAT!r} expected)")
    if document.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{str(json_path)!r} has decoder checkpoint version {document.get('version')!r}; this code reads {CHECKPOINT_VERSION}")
    return document


def load_decoder(path: str | Path, device: str = "cpu") -> LatentActionDecoder:
    """Load a decoder saved by :func:`save_decoder` (in eval mode, its fit report as ``.report``)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    document = read_decoder_json(path)
    weights_path, json_path = checkpoint_paths(path)
    try:
        config = DecoderConfig.from_dict(document["config"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"decoder config in {str(json_path)!r} is invalid: {error}") from error
    if not weights_path.is_file():
        raise FileNotFoundError(f"decoder checkpoint {str(path)!r}: no weights file {str(weights_path)!r}")
    try:
        tensors = load_file(str(weights_path), device=device)
    except (SafetensorError, OSError, ValueError) as error:
        raise ValueError(f"decoder weights {str(weights_path)!r} are corrupt or not safetensors: {error}") from error
    decoder = LatentActionDecoder(config)
    missing, unexpected = decoder.state_dict().keys() - tensors.keys(), tensors.keys() - decoder.state_dict().keys()
    if missing or unexpected:
        raise ValueError(
            f"decoder weights {str(weights_path)!r} do not match its config: "
            f"missing {sorted(missing)}, unexpected {sorted(unexpected)}"
        )
    try:
        decoder.load_state_dict(tensors)
    except RuntimeError as error:
        raise ValueError(f"decoder weights {str(weights_path)!r} do not match its config: {error}") from error
    decoder.report = document.get("report", {})
    return decoder.to(device).eval()
