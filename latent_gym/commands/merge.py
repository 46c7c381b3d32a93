"""``latent-gym merge``: join collection shards into one recording."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import tyro

from latent_gym.data.sharding import merge_recordings


@dataclass(frozen=True)
class Config:
    """Join the recordings of ``latent-gym collect --shard I/N`` runs into one dataset."""

    shards: Annotated[tuple[str, ...], tyro.conf.Positional, tyro.conf.arg(metavar="SHARD...")]
    """Recording folders to join."""
    out: str
    """New recording folder."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        if not self.shards:
            raise ValueError(f"merge needs at least one shard folder, got {list(self.shards)!r}")


def run(config: Config) -> int:
    count = merge_recordings(list(config.shards), config.out, show_progress=config.progress)
    print(f"merged {len(config.shards)} shard(s): {count} episode(s) in {config.out}")
    return 0
