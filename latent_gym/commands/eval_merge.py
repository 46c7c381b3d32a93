"""``latent-gym eval-merge``: the folders of an ``eval-policy --shard I/N`` run pooled into one evaluation.

    latent-gym eval-merge runs/eval.0 runs/eval.1 --out runs/eval

Writes what the unsharded ``eval-policy`` writes (``eval_info.json`` with the same seeds and
per-episode results in the same order, ``report.md``, a folder per task for a suite) and prints
the report. Shards of different evaluations, one shard twice and missing shards are refused
before anything is written (:func:`latent_gym.evaluation.merge_shards`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import tyro


@dataclass(frozen=True)
class Config:
    """Pool the folders of the shards of one evaluation (eval-policy --shard I/N) into one eval_info.json."""

    shards: Annotated[tuple[str, ...], tyro.conf.Positional, tyro.conf.arg(metavar="SHARD_DIR...")]
    """The shards' --out folders, every shard of the evaluation once, in any order."""
    out: str
    """New folder for the merged eval_info.json, report.md (and task folders of a suite)."""

    def __post_init__(self) -> None:
        if not self.shards:
            raise ValueError(f"eval-merge needs the folders of the shards to merge, got {list(self.shards)!r}")


def run(config: Config) -> int:
    from latent_gym.evaluation import merge_shards

    merged = merge_shards(config.shards, config.out)
    print(merged.report())
    print(f"merged {len(config.shards)} shards into {config.out}/eval_info.json")
    return 0
