"""Decoder checkpoints: a directory with ``config.json`` (config and fit report) and
``model.safetensors``, the layout every latent_gym model uses (:mod:`latent_gym.checkpoints`).

``save_decoder(decoder, "runs/decoder", report)`` writes ``runs/decoder/config.json`` and
``runs/decoder/model.safetensors``; ``load_decoder("runs/decoder")`` reads them back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from latent_gym.decoders.modeling import LatentActionDecoder


def save_decoder(decoder: LatentActionDecoder, directory: str | Path, report: dict[str, Any] | None = None) -> Path:
    """Write the decoder and ``report`` (its fit metrics; default: the report it was loaded
    with) into ``directory``; returns the directory."""
    if not isinstance(decoder, LatentActionDecoder):
        raise TypeError(f"save_decoder() needs a LatentActionDecoder, got {type(decoder).__name__}")
    if report is None:
        report = getattr(decoder, "checkpoint_extra", {}).get("report", {})
    return decoder.save(directory, extra={"report": report})


def read_decoder_info(directory: str | Path) -> dict[str, Any]:
    """The validated config.json of a decoder checkpoint: ``config`` and ``extra["report"]``."""
    return LatentActionDecoder.read_checkpoint_info(directory)


def load_decoder(directory: str | Path, device: str = "cpu") -> LatentActionDecoder:
    """Load a decoder saved by :func:`save_decoder` in eval mode; its fit report is
    ``decoder.checkpoint_extra["report"]``."""
    return LatentActionDecoder.load(directory, device)
