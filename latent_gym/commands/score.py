"""`latent-gym score`: the paper's proxy metrics of one or several LAM checkpoints on a dataset.

Probes are fitted on the latents of the dataset's training episodes and reported on its
held-out episodes (the same seeded episode split as `latent-gym train-lam`); SSIM gain and
MSE gain are pooled over the held-out transitions (summed numerators over summed denominators,
which one near-static pair cannot wreck), with the per-pair mean and median beside them.
Prints a Markdown table with one row per checkpoint, the frozen components each LAM ran
included, and, with --json, writes the numbers; a rerun with the same --json skips the
checkpoints already scored with the same settings (unless --force).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path



def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lam", nargs="+", required=True, metavar="DIR", help="LAM checkpoint folder(s) (model.safetensors + config.json)")
    parser.add_argument("--data", required=True, metavar="PATH", help="recorded dataset (from `latent-gym collect`)")
    parser.add_argument("--json", metavar="OUT", help="write the metrics here (and reuse the ones already in it)")
    parser.add_argument("--val-fraction", type=float, metavar="F", default=0.1, help="fraction of episodes held out (default 0.1, as train-lam)")
    parser.add_argument("--split-seed", type=int, metavar="S", default=0, help="seed of the episode split (default 0, as train-lam)")
    parser.add_argument("--max-pairs", type=int, metavar="N", default=None, help="use at most this many train and held-out transitions each (seeded subset)")
    parser.add_argument("--batch-size", type=int, metavar="B", default=64, help="frame pairs per LAM call (default 64)")
    parser.add_argument("--probe-seed", type=int, metavar="S", default=0, help="seed of the probes' initialization and batches")
    parser.add_argument("--device", metavar="DEV", default="cpu", help="torch device for the LAMs (default cpu)")
    parser.add_argument("--force", action="store_true", help="rescore checkpoints already in --json")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def _subset(transitions, max_pairs: int | None, seed: int):
    """At most ``max_pairs`` transitions, a seeded random subset kept in recording order."""
    from latent_gym.data import Transitions

    if max_pairs is None or len(transitions.obs) <= max_pairs:
        return transitions
    import numpy as np

    keep = np.sort(np.random.default_rng(seed).choice(len(transitions.obs), max_pairs, replace=False))
    return Transitions(transitions.obs[keep], transitions.actions[keep], transitions.next_obs[keep], transitions.episode[keep])


def _fingerprint(checkpoint: Path) -> dict:
    """What identifies a checkpoint's weights, so a retrained one is scored again."""
    weights = checkpoint / "model.safetensors"
    stat = weights.stat() if weights.is_file() else None
    return {"path": str(checkpoint.resolve()), "weights_bytes": stat.st_size if stat else None, "weights_mtime": stat.st_mtime if stat else None}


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


def _check_arguments(args) -> None:
    if not 0 < args.val_fraction < 1:
        raise ValueError(f"--val-fraction must be in (0, 1), got {args.val_fraction!r}")
    if args.max_pairs is not None and args.max_pairs < 2:
        raise ValueError(f"--max-pairs must be at least 2, got {args.max_pairs!r}")
    if args.batch_size < 1:
        raise ValueError(f"--batch-size must be positive, got {args.batch_size!r}")
    missing = [directory for directory in args.lam if not Path(directory).is_dir()]
    if missing:
        raise FileNotFoundError(f"LAM checkpoint folder(s) not found: {', '.join(missing)}")
    if not Path(args.data).exists():
        raise FileNotFoundError(f"dataset not found: {args.data}")


def _score_all(args) -> dict[str, dict]:
    from tqdm import tqdm

    from latent_gym import lam as lam_module
    from latent_gym.data import load_transitions
    from latent_gym.metrics import proxy_metrics

    settings = {
        "data": str(Path(args.data).resolve()),
        "val_fraction": args.val_fraction,
        "split_seed": args.split_seed,
        "max_pairs": args.max_pairs,
        "probe_seed": args.probe_seed,
        "gains": "pooled+mean+median",  # results of older versions (ssim_gain = per-pair mean) are scored again
    }
    json_path = Path(args.json) if args.json else None
    previous = {} if args.force else _read_previous(json_path, settings)
    train = _subset(load_transitions(args.data, "train", args.val_fraction, args.split_seed), args.max_pairs, args.split_seed)
    val = _subset(load_transitions(args.data, "val", args.val_fraction, args.split_seed), args.max_pairs, args.split_seed)
    results: dict[str, dict] = {}
    for directory in args.lam:
        fingerprint = _fingerprint(Path(directory))
        cached = previous.get(directory)
        if cached is not None and cached.get("checkpoint") == fingerprint:
            results[directory] = cached
            continue
        model = lam_module.load(directory, device=args.device)
        # Encoding visits every pair once; scoring the FDM visits the held-out ones again.
        total = len(train.obs) + len(val.obs) + (len(val.obs) if model.can_predict else 0)
        with tqdm(total=total, desc=f"score {directory}", unit="pair", disable=args.no_progress, file=sys.stderr) as bar:
            metrics = proxy_metrics(model, train, val, batch_size=args.batch_size, seed=args.probe_seed, progress=bar.update)
        results[directory] = {**{key: _json_safe(value) for key, value in metrics.items()}, "checkpoint": fingerprint}
        if json_path is not None:
            # Written after every checkpoint, so an interrupted run resumes where it stopped.
            json_path.parent.mkdir(parents=True, exist_ok=True)
            json_path.write_text(json.dumps({"settings": settings, "results": {**previous, **results}}, indent=2))
    return results


def run(args) -> int:
    from latent_gym.metrics import markdown_table

    _check_arguments(args)
    results = _score_all(args)
    print(markdown_table(results))
    return 0
