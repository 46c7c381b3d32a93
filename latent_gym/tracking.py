"""Experiment tracking beside ``metrics.jsonl``: TensorBoard event files or an offline W&B run.

``log = "tensorboard"`` writes ``OUT/tensorboard/events.out.tfevents.*`` (read them with
``tensorboard --logdir OUT``); ``log = "wandb"`` writes an offline run under ``OUT/wandb/`` that
``wandb sync OUT/wandb/offline-run-*`` uploads when the user wants to. Every record of a training's
:class:`~latent_gym.training.loop.Metrics` becomes scalars named ``<split>/<key>`` at its step.
Both are off by default; their packages come with ``pip install "latent-gym[tracking]"``.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

TRACKERS = ("none", "tensorboard", "wandb")
"""Values of the ``log`` setting of train-lam, train-policy and the PPO baselines."""
TRACKING_DIRS = ("tensorboard", "wandb")
"""Folders the trackers write inside a run's output folder."""


_LABELS: contextvars.ContextVar[dict | None] = contextvars.ContextVar("tracking_labels", default=None)


@contextlib.contextmanager
def labelled_runs(**labels: Any):
    """Runs opened inside get these ``name``, ``group`` and ``tags`` (the orchestrator knows them
    best: a study names a stage's run after the stage, groups it by study and tags it by kind)."""
    token = _LABELS.set({**(_LABELS.get() or {}), **labels})
    try:
        yield
    finally:
        _LABELS.reset(token)


class Tracker(Protocol):
    def log(self, record: Mapping[str, Any]) -> None: ...

    def close(self) -> None: ...


def scalars(record: Mapping[str, Any]) -> tuple[int, dict[str, float]]:
    """(step, {"<split>/<key>": value}) of a metrics record's finite numbers."""
    split = str(record.get("split", "train"))
    values = {
        f"{split}/{key}": float(value)
        for key, value in record.items()
        if key not in ("step", "split") and isinstance(value, (int, float)) and not isinstance(value, bool)
        if math.isfinite(value)
    }
    return int(record.get("step", 0)), values


class TensorBoardTracker:
    """Scalars in TensorBoard event files (``torch.utils.tensorboard``), flushed with every record
    so a killed run keeps what it logged."""

    def __init__(self, out: Path):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as error:
            raise ImportError('log="tensorboard" needs the tensorboard package: pip install "latent-gym[tracking]"') from error
        self.writer = SummaryWriter(log_dir=str(Path(out) / "tensorboard"))

    def log(self, record: Mapping[str, Any]) -> None:
        step, values = scalars(record)
        for name, value in values.items():
            self.writer.add_scalar(name, value, step)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


class WandbTracker:
    """An offline Weights & Biases run in ``OUT/wandb`` (one per output folder: a resumed run
    continues it), grouped and tagged as the caller says."""

    def __init__(self, out: Path, name: str, group: str | None, tags: Sequence[str], config: Mapping[str, Any]):
        try:
            import wandb
        except ImportError as error:
            raise ImportError('log="wandb" needs the wandb package: pip install "latent-gym[tracking]"') from error
        out = Path(out).resolve()
        out.mkdir(parents=True, exist_ok=True)
        run_id = hashlib.sha256(str(out).encode()).hexdigest()[:12]  # the same folder continues the same run
        self.run = wandb.init(
            project="latent_gym", dir=str(out), mode="offline", id=run_id, resume="allow", name=name,
            group=group, tags=list(tags), config=dict(config), reinit="create_new",
        )  # fmt: skip

    def log(self, record: Mapping[str, Any]) -> None:
        step, values = scalars(record)
        if values:
            self.run.log(values, step=step)

    def close(self) -> None:
        self.run.finish()


def open_tracker(
    kind: str,
    out: str | Path,
    *,
    name: str | None = None,
    group: str | None = None,
    tags: Sequence[str] = (),
    config: Mapping[str, Any] | None = None,
) -> Tracker | None:
    """The tracker ``kind`` names (:data:`TRACKERS`) writing into ``out``; None for ``"none"``."""
    if kind not in TRACKERS:
        raise ValueError(f"log must be one of {list(TRACKERS)}, got {kind!r}")
    labels = _LABELS.get() or {}
    name, group, tags = labels.get("name", name), labels.get("group", group), labels.get("tags", tags)
    if kind == "tensorboard":
        return TensorBoardTracker(Path(out))
    if kind == "wandb":
        return WandbTracker(Path(out), name or Path(out).name, group, tags, config or {})
    return None
