"""``latent-gym collect``: record episodes of an env as a lossless Minari recording."""

from __future__ import annotations

import argparse

from latent_gym.data.collection import CollectConfig, collect
from latent_gym.data.policies import POLICIES
from latent_gym.data.sharding import Shard


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="Gymnasium id, e.g. latent_gym/FrankaLiftCube-v0 or Meta-World/MT1")
    parser.add_argument("--task", default=None, help="task of a multi-task suite, e.g. pick-place-v3 for Meta-World/MT1")
    parser.add_argument("--policy", choices=POLICIES, default="expert", help="scripted expert or uniform random actions")
    parser.add_argument("--episodes", type=int, required=True, help="total episodes over all shards")
    parser.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise on expert actions")
    parser.add_argument("--expert-style", choices=("human", "fast"), default="human", help="pace of the scripted expert")
    parser.add_argument("--seed", type=int, default=0, help="episode i uses seed SEED + i")
    parser.add_argument("--out", required=True, help="recording folder")
    parser.add_argument("--image-size", type=int, default=128, help="square frame side in pixels")
    parser.add_argument("--camera", default=None, help="camera to record (default: the env's default)")
    parser.add_argument("--shard", type=shard_argument, default=Shard(), metavar="I/N", help="collect episodes i with i %% N == I")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted recording at --out")
    parser.add_argument("--max-steps", type=int, default=None, help="truncate episodes after this many steps")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def shard_argument(text: str) -> Shard:
    try:
        return Shard.parse(text)
    except ValueError as error:  # argparse shows ArgumentTypeError messages, not ValueError ones
        raise argparse.ArgumentTypeError(str(error)) from None


def run(args: argparse.Namespace) -> int:
    config = CollectConfig(
        env_id=args.env, out=args.out, episodes=args.episodes, policy=args.policy, noise=args.noise,
        expert_style=args.expert_style, seed=args.seed, image_size=args.image_size, camera=args.camera, task=args.task, shard=args.shard,
        resume=args.resume, max_steps=args.max_steps, show_progress=not args.no_progress,
    )
    result = collect(config)
    print(f"recorded {result.recorded} episode(s), {result.skipped} already present; {result.total} in {args.out}")
    return 0
