"""Content fingerprints of stage outputs: what a cell's data, LAM and annotation were, byte for byte.

A stage key names a computation (its kind, config and inputs); two runs of one key on two machines,
or before and after a code change, can still produce different bytes. A fingerprint names the
bytes: the sha256 of every file a stage wrote (relative path and content; a link by its target),
leaving out the files that record how the run went rather than what it made (training curves,
trainer state, timings). The cache stores it in ``stage.json`` when a stage is done; records
written before fingerprints existed get theirs computed from ``output/`` when read.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from latent_gym.tracking import TRACKING_DIRS

RUN_FILES = frozenset({"metrics.jsonl", "trainer_state.json", "trainer_state.safetensors", "training_curve.png", "log.txt"})
"""Files that describe a run (its curve, optimizer and RNG state, timings), not what it made."""
RUN_DIRS = frozenset(TRACKING_DIRS)
"""Folders of a run's tracker (TensorBoard events, an offline W&B run)."""
DIGITS = 16


def output_fingerprint(folder: str | os.PathLike) -> str:
    """sha256 (16 hex digits) of the files under ``folder`` except :data:`RUN_FILES`, in path order."""
    folder = Path(folder)
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        relative = path.relative_to(folder).as_posix()
        if path.is_symlink():
            digest.update(f"link {relative} -> {os.readlink(path)}\n".encode())
        elif path.is_file() and path.name not in RUN_FILES and not set(path.relative_to(folder).parts) & RUN_DIRS:
            digest.update(f"file {relative}\n".encode())
            with open(path, "rb") as handle:
                for block in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(block)
    return digest.hexdigest()[:DIGITS]


def stage_fingerprint(record: dict | None, output: str | os.PathLike) -> str | None:
    """The fingerprint of a done stage: its record's, else computed from its ``output`` folder; None if not done."""
    if record is None or record.get("state") != "done":
        return None
    if record.get("fingerprint"):
        return record["fingerprint"]
    return output_fingerprint(output) if Path(output).is_dir() else None


def combined(fingerprints) -> str | None:
    """One fingerprint for several (order-independent); None if any is missing."""
    values = list(fingerprints)
    if not values or any(value is None for value in values):
        return None
    return hashlib.sha256(" ".join(sorted(values)).encode()).hexdigest()[:DIGITS]
