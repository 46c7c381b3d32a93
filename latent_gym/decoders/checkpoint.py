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


def format_decoder_fit(decoder: LatentActionDecoder, directory: str | Path) -> str:
    """What ``latent-gym fit-decoder`` (and the demo) print about a fitted, saved decoder: its
    physical-action MSE (held out and train, per dim) and where it is."""
    report = getattr(decoder, "checkpoint_extra", {}).get("report", {})
    rows = ["| split | pairs | MSE | MSE per action dim |", "| --- | --- | --- | --- |"]
    for split in ("val", "train"):
        errors = report.get(split)
        if errors:
            per_dim = ", ".join(f"{value:.4g}" for value in errors["mse_per_dim"])
            rows.append(f"| {split} | {errors['pairs']} | {errors['mse']:.4g} | {per_dim} |")
    if report.get("val_mean_action_mse") is not None:
        rows.append(f"| val, mean-action baseline | {report['val']['pairs']} | {report['val_mean_action_mse']:.4g} | |")
    return "\n".join(
        [
            f"physical-action error of the {decoder.config.kind} decoder (d_z={decoder.latent_dim} -> d_a={decoder.action_dim}):",
            *rows,
            f"decoder written to {directory} (config.json + model.safetensors)",
        ]
    )
