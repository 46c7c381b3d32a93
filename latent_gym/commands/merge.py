"""``latent-gym merge``: join collection shards into one recording."""

from __future__ import annotations

import argparse

from latent_gym.data.sharding import merge_recordings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("shards", nargs="+", metavar="SHARD", help="recording folders to join")
    parser.add_argument("--out", required=True, help="new recording folder")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    count = merge_recordings(args.shards, args.out, show_progress=not args.no_progress)
    print(f"merged {len(args.shards)} shard(s): {count} episode(s) in {args.out}")
    return 0
