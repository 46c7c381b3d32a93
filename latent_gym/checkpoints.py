"""One checkpoint shape for every model (LAM, decoder, policy): a directory holding

- ``config.json``: ``{"format": ..., "version": ..., "config": {...}, "extra": {...}}`` plus any
  fields the model adds for readers (a LAM's ``resolved_components``);
- ``model.safetensors``: the tensors of the model's state dict.

No pickled code: loading rebuilds the model from its config and fills in the tensors. A model
class gets ``save`` / ``load`` / ``read_checkpoint_info`` by mixing in :class:`CheckpointMixin`
and naming its format, version and config class; ``latent_gym.load(path)`` loads any of them
(:mod:`latent_gym.loading`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, ClassVar

import torch

from latent_gym.atomic_files import write_files_together

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks (weights files can be large)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_config_document(directory: str | Path, hint: str = "") -> Any:
    """The parsed ``config.json`` of a checkpoint directory, whatever model it holds (``hint`` is
    appended to the error for a path that is not one)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"checkpoint directory not found: {str(directory)!r}" + hint)
    path = directory / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(directory)!r} has no {CONFIG_FILE}" + hint)
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not valid JSON: {error}") from error


class CheckpointMixin:
    """``save(directory)`` and ``load(directory)`` for an ``nn.Module`` built from one config.

    A subclass sets the class variables and may override the hooks below; the config class
    needs ``to_dict()`` and ``from_dict(data)`` (raising ValueError/TypeError on bad data).
    """

    checkpoint_format: ClassVar[str]
    """Value of config.json's "format": what kind of model the directory holds."""
    checkpoint_version: ClassVar[int]
    """Version written; ``load`` reads this one and older ones that :meth:`upgrade_document` knows."""
    config_class: ClassVar[type]
    """Class of ``self.config``."""

    checkpoint_extra: dict[str, Any]
    """The ``extra`` dict the model was saved with (set by ``load``; ``{}`` for a fresh model)."""

    # -- hooks ------------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config):
        """A model with fresh weights for ``config`` (a subclass may pick the concrete class)."""
        return cls(config)

    def checkpoint_state(self) -> dict[str, torch.Tensor]:
        """The tensors the checkpoint holds (default: the whole state dict)."""
        return self.state_dict()

    def checkpoint_fields(self) -> dict[str, Any]:
        """Extra top-level config.json fields for readers (never read back by ``load``)."""
        return {}

    @classmethod
    def upgrade_document(cls, document: dict[str, Any], path: Path) -> dict[str, Any]:
        """Turn an older version's config.json into the current one; default: no older versions."""
        raise ValueError(
            f"{path} has {cls.checkpoint_format} checkpoint version {document.get('version')!r}; "
            f"this latent_gym reads version {cls.checkpoint_version}"
        )

    @classmethod
    def missing_checkpoint_hint(cls, directory: Path) -> str:
        """Appended to the error for a path that is not a checkpoint directory."""
        return ""

    # -- saving -----------------------------------------------------------------------------
    def save(self, directory: str | Path, extra: dict[str, Any] | None = None) -> Path:
        """Write config.json and model.safetensors into ``directory`` (created if needed), both or
        neither. ``extra`` (JSON-serializable: a fit report, the training step) is stored in
        config.json. Returns the directory."""
        from safetensors.torch import save_file

        directory = Path(directory)
        if directory.exists() and not directory.is_dir():
            raise NotADirectoryError(f"checkpoint directory {str(directory)!r} is a file; name a directory")
        document = {
            "format": self.checkpoint_format,
            "version": self.checkpoint_version,
            "config": self.config.to_dict(),
            **self.checkpoint_fields(),
            "extra": extra or {},
        }
        try:
            text = json.dumps(document, indent=2, sort_keys=True) + "\n"
        except TypeError as error:
            raise ValueError(f"extra must be JSON-serializable: {error}") from error
        # safetensors refuses shared or non-contiguous storage: store independent contiguous copies.
        tensors = {
            key: value.detach().cpu().clone(memory_format=torch.contiguous_format)
            for key, value in self.checkpoint_state().items()
        }
        # config.json last: readers check it first, so a crash between the renames shows as a mismatch.
        write_files_together(
            {
                directory / WEIGHTS_FILE: lambda path: save_file(tensors, str(path), metadata={"format": self.checkpoint_format}),
                directory / CONFIG_FILE: lambda path: path.write_text(text),
            }
        )
        self.checkpoint_extra = document["extra"]
        return directory

    # -- loading ----------------------------------------------------------------------------
    @classmethod
    def read_checkpoint_info(cls, directory: str | Path) -> dict[str, Any]:
        """The parsed, validated config.json of a checkpoint directory (upgraded to the current
        version): ``{"format", "version", "config", "extra", ...}``."""
        directory = Path(directory)
        path = directory / CONFIG_FILE
        document = read_config_document(directory, cls.missing_checkpoint_hint(directory))
        if not isinstance(document, dict) or document.get("format") != cls.checkpoint_format or "config" not in document:
            found = document.get("format") if isinstance(document, dict) else None
            raise ValueError(
                f"{path} is not a {cls.checkpoint_format} checkpoint (format {found!r}, expected "
                f"{cls.checkpoint_format!r} with a 'config')"
            )
        if document.get("version") != cls.checkpoint_version:
            document = cls.upgrade_document(document, path)
        return document

    @classmethod
    def load(cls, directory: str | Path, device: str | torch.device = "cpu"):
        """Rebuild a saved model in eval mode on ``device``; ``checkpoint_extra`` holds its ``extra``."""
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        directory = Path(directory)
        document = cls.read_checkpoint_info(directory)
        try:
            config = cls.config_class.from_dict(document["config"])
        except (TypeError, ValueError) as error:
            raise ValueError(f"{directory / CONFIG_FILE}: invalid config: {error}") from error
        weights = directory / WEIGHTS_FILE
        if not weights.is_file():
            raise FileNotFoundError(f"checkpoint {str(directory)!r} has no {WEIGHTS_FILE}")
        try:
            state = load_file(str(weights))
        except (SafetensorError, OSError, ValueError, RuntimeError) as error:
            raise ValueError(f"{weights} is corrupt or not a safetensors file: {error}") from error
        model = cls.from_config(config)
        expected = model.checkpoint_state()
        missing, unexpected = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
        mismatched = [
            f"{key}: saved {tuple(state[key].shape)}, config needs {tuple(expected[key].shape)}"
            for key in sorted(set(state) & set(expected))
            if state[key].shape != expected[key].shape
        ]
        if missing or unexpected or mismatched:
            raise ValueError(
                f"{weights} does not match {CONFIG_FILE}: missing {missing[:5]}, unexpected "
                f"{unexpected[:5]}, shape mismatches {mismatched[:5]}"
            )
        # strict=False: checkpoint_state may leave out frozen weights loaded from their own files.
        model.load_state_dict(state, strict=False)
        model.checkpoint_extra = document.get("extra", {})
        return model.to(device).eval()
