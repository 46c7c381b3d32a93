"""Cost of acting through LatentActionSpace, against the same physical actions on the bare env.

Each wrapped run records the physical actions it sent (``info["physical_action"]``); the bare
env then replays exactly those actions from the same seed, so the difference is the decoder's
cost alone (random physical actions would drive the controller differently). Settings: one env
with an MLP decoder (d_z=32, 256x256) and with an o_t-conditioned one, and a SyncVectorEnv of
--num-envs sub-envs decoding inside each sub-env or in one batched latent_gym.wrappers.vector.LatentActionSpace call.
Decoders are untrained (cost does not depend on the weights). Best of --repeats runs.

    python benchmarks/latent_action_space.py --steps 200 --num-envs 8
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import torch

import latent_gym  # noqa: F401
from latent_gym.config_checks import check_int
from latent_gym.decoders import DecoderConfig, LatentActionDecoder
from latent_gym.wrappers import LatentActionSpace, vector


@dataclass
class Args:
    """Cost of acting through LatentActionSpace, against the same physical actions on the bare env."""

    env: str = "latent_gym/FrankaLiftCube-v0"
    """Physical task the decoders act on."""
    image_size: int = 64
    """Frame side of the env's pixel observations."""
    steps: int = 200
    """Env steps per run (per sub-env for vector envs: steps / num-envs)."""
    num_envs: int = 8
    """SyncVectorEnv sub-envs of the vector rows."""
    repeats: int = 3
    """Runs per setting; the best is reported."""
    threads: int = 1
    """torch threads of the decoders."""

    def __post_init__(self) -> None:
        for field_name in ("image_size", "steps", "num_envs", "repeats", "threads"):
            check_int(field_name, getattr(self, field_name))
        if self.env not in gym.registry:
            raise ValueError(f"env must be a registered id, got {self.env!r}")


def timed_run(env, actions_or_steps, seed: int = 0) -> tuple[float, list]:
    """Seconds to step ``env`` through the given actions (or that many random ones), and the
    physical actions it reported."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    scripted = not isinstance(actions_or_steps, int)
    steps = len(actions_or_steps) if scripted else actions_or_steps
    sent = []
    start = time.perf_counter()
    for index in range(steps):
        action = actions_or_steps[index] if scripted else env.action_space.sample()
        *_, info = env.step(action)
        sent.append(info.get("physical_action"))
    return time.perf_counter() - start, sent


def overhead(make_wrapped, make_bare, steps: int, repeats: int) -> tuple[float, float]:
    """(wrapped steps/s, bare steps/s on the same physical actions), best of ``repeats``."""
    wrapped_best, bare_best = float("inf"), float("inf")
    for _ in range(repeats):
        wrapped = make_wrapped()
        seconds, sent = timed_run(wrapped, steps)
        wrapped.close()
        wrapped_best = min(wrapped_best, seconds)
        bare = make_bare()
        bare_seconds, _ = timed_run(bare, sent)
        bare.close()
        bare_best = min(bare_best, bare_seconds)
    return steps / wrapped_best, steps / bare_best


def main(args: Args) -> None:
    torch.set_num_threads(args.threads)

    def make():
        # No time limit: every step is a real transition in both runs.
        return gym.make(args.env, image_size=args.image_size, max_episode_steps=10**9)

    action_dim = make().action_space.shape[0]
    decoders = {kind: LatentActionDecoder(DecoderConfig(32, action_dim, condition_on_obs=kind == "o_t-conditioned MLP")).eval()
                for kind in ("MLP", "o_t-conditioned MLP")}  # fmt: skip
    rows = []
    for kind, decoder in decoders.items():
        rows.append((f"1 env, {kind}", *overhead(lambda: LatentActionSpace(make(), decoder), make, args.steps, args.repeats)))
        vector_steps = max(1, args.steps // args.num_envs)
        n = args.num_envs

        def bare_vector():
            return gym.vector.SyncVectorEnv([make] * n)

        per_env = overhead(
            lambda: gym.vector.SyncVectorEnv([lambda: LatentActionSpace(make(), decoder)] * n),
            bare_vector,
            vector_steps,
            args.repeats,
        )
        batched = overhead(lambda: vector.LatentActionSpace(bare_vector(), decoder), bare_vector, vector_steps, args.repeats)
        rows.append((f"{n} sync sub-envs, {kind} inside each sub-env", per_env[0] * n, per_env[1] * n))
        rows.append((f"{n} sync sub-envs, {kind} batched (vector.LatentActionSpace)", batched[0] * n, batched[1] * n))
    print(f"{args.env} at {args.image_size}x{args.image_size}, torch threads {args.threads}, best of {args.repeats}\n")
    print("| setting | wrapped steps/s | bare steps/s (same actions) | overhead |\n| --- | --- | --- | --- |")
    for label, wrapped, bare in rows:
        print(f"| {label} | {wrapped:.1f} | {bare:.1f} | {100 * (bare / wrapped - 1):+.0f}% |")


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("latent_action_space.py", lambda: main(parsed)))
