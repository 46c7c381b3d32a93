"""``latent-gym collect``: record episodes of an env as a lossless Minari recording."""

from __future__ import annotations

import tyro
from tyro.constructors import PrimitiveConstructorSpec

from latent_gym.data.collection import CollectConfig, collect
from latent_gym.data.sharding import Shard

Config = CollectConfig

SHARD_FLAG = PrimitiveConstructorSpec(
    nargs=1,
    metavar="I/N",
    instance_from_str=lambda args: Shard.parse(args[0]),
    is_instance=lambda value: isinstance(value, Shard),
    str_from_instance=lambda shard: [str(shard)],
)
"""A :class:`~latent_gym.data.Shard` field as one ``--shard I/N`` flag (here and in ``eval-policy``)."""

FLAGS = {
    CollectConfig: {
        "env_id": tyro.conf.arg(aliases=("--env",)),
        "show_progress": tyro.conf.arg(aliases=("--progress",)),  # so --no-progress, as in every command
        "shard": SHARD_FLAG,
    },
}


def run(config: CollectConfig) -> int:
    print(collect(config).summary())
    return 0
