"""The paper's proxy metrics of one or several LAM checkpoints on a recording (``latent-gym score``,
the study's ``score`` stage, the demo).

Probes are fitted on the latents of the recording's training episodes and reported on its
held-out episodes (the same seeded episode split as ``latent-gym train-lam``); SSIM gain and
MSE gain are pooled over the held-out transitions (summed numerators over summed denominators,
which one near-static pair cannot wreck), with the per-pair mean and median beside them. With a
metrics file, a rerun skips the checkpoints already scored with the same settings.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from latent_gym.config_checks import check_int


@dataclass(frozen=True)
class ScoreSettings:
    """How the proxy metrics are measured: the episode split, the pairs used, the probes' seed."""

    val_fraction: float = 0.1
    """Fraction of episodes held out (as train-lam)."""
    split_seed: int = 0
    """Seed of the episode split (as train-lam)."""
    max_pairs: int | None = None
    """Use at most this many train and held-out transitions each (seeded subset)."""
    batch_size: int = 64
    """Frame pairs per LAM call."""
    probe_seed: int = 0
    """Seed of the probes' initialization and batches."""

    def __post_init__(self) -> None:
        if not 0 < self.val_fraction < 1:
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction!r}")
        if self.max_pairs is not None:
            check_int("max_pairs", self.max_pairs, minimum=2)
        check_int("batch_size", self.batch_size)


@dataclass(frozen=True)
class ScoreConfig:
    """Score LAM checkpoints on a recording: probes, SSIM/MSE gains, composite."""

    lam: tuple[str, ...]
    """LAM checkpoint folder(s) (model.safetensors + config.json)."""
    data: str
    """Recorded dataset (from ``latent-gym collect``)."""
    json: str | None = None
    """Write the metrics here (and reuse the ones already in it)."""
    settings: ScoreSettings = field(default_factory=ScoreSettings)
    """How the metrics are measured."""
    device: str = "cpu"
    """torch device for the LAMs."""
    force: bool = False
    """Rescore checkpoints already in ``json``."""
    progress: bool = True
    """Show the progress bars."""

    def __post_init__(self) -> None:
        if not self.lam:
            raise ValueError(f"lam must name at least one checkpoint folder, got {list(self.lam)!r}")


def _subset(transitions, max_pairs: int | None, seed: int):
    """At most ``max_pairs`` transitions, a seeded random subset kept in recording order."""
    from latent_gym.data import Transitions

    if max_pairs is None or len(transitions.obs) <= max_pairs:
        return transitions
    import numpy as np

    keep = np.sort(np.random.default_rng(seed).choice(len(transitions.obs), max_pairs, replace=False))
    actions = None if transitions.actions is None else transitions.actions[keep]
    return Transitions(transitions.obs[keep], actions, transitions.next_obs[keep], transitions.episode[keep])


def _fingerprint(checkpoint: Path) -> dict:
    """What identifies a checkpoint's weights, so a retrained one is scored again."""
    weights = checkpoint / "model.safetensors"
    stat = weights.stat() if weights.is_file() else None
    return {
        "path": str(checkpoint.resolve()),
        "weights_bytes": stat.st_size if stat else None,
        "weights_mtime": stat.st_mtime if stat else None,
    }


def _read_previous(path: Path | None, settings: dict) -> dict:
    if path is None or not path.is_file():
        return {}
    try:
        document = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"--json {path} exists but is not valid JSON ({error}); remove it or pass another file") from None
    if not isinstance(document, dict) or document.get("settings") != settings:
        return {}
    return document.get("results", {})


def _json_safe(value):
    return None if isinstance(value, float) and math.isnan(value) else value


def _check_paths(config: ScoreConfig) -> None:
    missing = [directory for directory in config.lam if not Path(directory).is_dir()]
    if missing:
        raise FileNotFoundError(f"LAM checkpoint folder(s) not found: {', '.join(missing)}")
    if not Path(config.data).exists():
        raise FileNotFoundError(f"dataset not found: {config.data}")


def score_checkpoints(config: ScoreConfig) -> dict[str, dict]:
    """Metrics of every checkpoint in ``config.lam``, by folder (written to ``config.json``, the metrics file, as each finishes)."""
    from tqdm import tqdm

    from latent_gym import lam as lam_module
    from latent_gym.data import load_transitions
    from latent_gym.data.action_labels import require_labelled
    from latent_gym.metrics import proxy_metrics

    _check_paths(config)
    require_labelled(config.data, "--data", reason="the probes regress the recorded actions from the latents")
    measured = config.settings
    settings = {
        "data": str(Path(config.data).resolve()),
        "val_fraction": measured.val_fraction,
        "split_seed": measured.split_seed,
        "max_pairs": measured.max_pairs,
        "probe_seed": measured.probe_seed,
        "gains": "pooled+mean+median",  # results of older versions (ssim_gain = per-pair mean) are scored again
    }
    json_path = Path(config.json) if config.json else None
    previous = {} if config.force else _read_previous(json_path, settings)
    train, val = (
        _subset(
            load_transitions(config.data, split, measured.val_fraction, measured.split_seed),
            measured.max_pairs,
            measured.split_seed,
        )
        for split in ("train", "val")
    )
    results: dict[str, dict] = {}
    for directory in config.lam:
        fingerprint = _fingerprint(Path(directory))
        cached = previous.get(directory)
        if cached is not None and cached.get("checkpoint") == fingerprint:
            results[directory] = cached
            continue
        model = lam_module.load(directory, device=config.device)
        # Encoding visits every pair once; scoring the FDM visits the held-out ones again.
        total = len(train.obs) + len(val.obs) + (len(val.obs) if model.can_predict else 0)
        with tqdm(total=total, desc=f"score {directory}", unit="pair", disable=not config.progress, file=sys.stderr) as bar:
            metrics = proxy_metrics(
                model, train, val, batch_size=measured.batch_size, seed=measured.probe_seed, progress=bar.update
            )
        results[directory] = {**{key: _json_safe(value) for key, value in metrics.items()}, "checkpoint": fingerprint}
        if json_path is not None:
            # Written after every checkpoint, so an interrupted run resumes where it stopped.
            json_path.parent.mkdir(parents=True, exist_ok=True)
            json_path.write_text(json.dumps({"settings": settings, "results": {**previous, **results}}, indent=2))
    return results
