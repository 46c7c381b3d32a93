"""How much AnnotateLatentActions + ScoreLatentActions add to an env's step time.

Target (issue 5): at most 30% on top of the env step, for a single env and for 8
AsyncVectorEnv sub-envs with the LAM batched across them. The LAM is the default small one
(``LAMConfig()``, untrained weights: the timing does not depend on training) or --lam DIR.

    python benchmarks/wrapper_overhead.py                      # default task, 8 sub-envs
    python benchmarks/wrapper_overhead.py --env latent_gym/AlohaTransferCube-v0 --steps 100
    python benchmarks/wrapper_overhead.py --device cuda        # the LAM on a GPU
    python benchmarks/wrapper_overhead.py --lam-width 8        # a 0.12 M-parameter LAM

Prints a Markdown table (also written next to --json as .md): milliseconds per (vector) step of the bare env, with annotation, and
with annotation + scoring (which reuses the annotator's latents), and the overhead in percent.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

TARGET_OVERHEAD = 0.30


def default_env_id() -> str:
    import latent_gym.envs  # noqa: F401  (registers the ids)
    from latent_gym.envs.aloha import ALOHA_TASKS
    from latent_gym.envs.franka import FRANKA_TASKS

    tasks = FRANKA_TASKS or ALOHA_TASKS
    if not tasks:
        raise SystemExit("no latent_gym task is registered yet: pass --env ID")
    return f"latent_gym/{tasks[0][0]}"


def make_lam(directory: str | None, image_size: int, width: int | None, device: str):
    from latent_gym.lam import LAMConfig, build, load

    if directory:
        return load(directory, device=device).eval()
    return build(LAMConfig(image_size=image_size, width=width)).to(device).eval()


def timed_steps(env, steps: int, vector: bool, seed: int = 0) -> float:
    """Mean seconds per step over ``steps`` steps of random actions (resets not timed for a
    single env; a vector env autoresets inside its steps, as it would in training)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(3):  # warm-up: renderer contexts, first LAM calls
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if not vector and (terminated or truncated):
            env.reset()
    total = 0.0
    for _ in range(steps):
        action = env.action_space.sample()
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        total += time.perf_counter() - start
        if not vector and (terminated or truncated):
            env.reset()
    return total / steps


def measure(make_env, lam, steps: int, vector: bool, rounds: int) -> dict[str, float]:
    """Median seconds per step of each wrapper stack over ``rounds`` rounds; the stacks take
    turns within every round, so load from other processes hits them alike."""
    import statistics

    from latent_gym.wrappers.annotate_latent_actions import AnnotateLatentActions
    from latent_gym.wrappers.score_latent_actions import ScoreLatentActions

    stacks = {
        "env": lambda env: env,
        "annotate": lambda env: AnnotateLatentActions(env, lam),
        "annotate+score": lambda env: ScoreLatentActions(AnnotateLatentActions(env, lam), lam),
    }
    samples: dict[str, list[float]] = {name: [] for name in stacks}
    for round_index in range(rounds):
        for name, wrap in stacks.items():
            env = wrap(make_env())
            try:
                samples[name].append(timed_steps(env, steps, vector, seed=round_index))
            finally:
                env.close()
    return {name: statistics.median(values) for name, values in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", help="Gymnasium id (default: the first registered latent_gym Franka task)")
    parser.add_argument("--env-kwargs", default='{"obs_type": "pixels"}', help="JSON keyword arguments for gym.make")
    parser.add_argument("--lam", help="LAM checkpoint folder (default: an untrained LAMConfig() model)")
    parser.add_argument("--lam-image-size", type=int, default=64, help="image side of the default LAM (default 64)")
    parser.add_argument("--lam-width", type=int, help="base channel width of the default LAM (default: LAMConfig's 32)")
    parser.add_argument("--device", default="cpu", help="torch device of the LAM, e.g. cuda (default cpu)")
    parser.add_argument("--steps", type=int, default=200, help="timed steps per configuration")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per stack; medians are reported (default 3)")
    parser.add_argument("--num-envs", type=int, default=8, help="AsyncVectorEnv sub-envs (0 skips the vector rows)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for the LAM in the main process (default 1)")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()

    torch.set_num_threads(args.threads)
    env_id = args.env or default_env_id()
    env_kwargs = json.loads(args.env_kwargs)
    lam = make_lam(args.lam, args.lam_image_size, args.lam_width, args.device)

    def make_single():
        import latent_gym.envs  # noqa: F401

        return gym.make(env_id, **env_kwargs)

    rows = {"single env": measure(make_single, lam, args.steps, vector=False, rounds=args.rounds)}
    if args.num_envs:
        def make_vector():
            # spawn, not fork: a child forked after this process opened an EGL context hangs.
            return gym.vector.AsyncVectorEnv([make_single] * args.num_envs, context="spawn")

        rows[f"{args.num_envs} AsyncVectorEnv sub-envs"] = measure(make_vector, lam, max(args.steps // 4, 10), vector=True, rounds=args.rounds)

    default_lam = f"LAMConfig(image_size={args.lam_image_size}" + (f", width={args.lam_width})" if args.lam_width else ")")
    lines = [f"env {env_id} {env_kwargs}, LAM {args.lam or default_lam} "
             f"({sum(p.numel() for p in lam.parameters()) / 1e6:.2f} M parameters) on {args.device}, "
             f"torch threads {args.threads}, {os.cpu_count()} CPUs, medians of {args.rounds} alternating rounds", "",
             "| Setting | env ms/step | + annotate ms/step | + annotate + score ms/step | annotate overhead | annotate + score overhead | within 30% |",
             "|---|---|---|---|---|---|---|"]
    figures = {}
    for name, times in rows.items():
        base = times["env"]
        annotate, both = times["annotate"] / base - 1, times["annotate+score"] / base - 1
        figures[name] = {**{key: value * 1e3 for key, value in times.items()}, "annotate_overhead": annotate, "annotate_score_overhead": both}
        lines.append(f"| {name} | {base * 1e3:.2f} | {times['annotate'] * 1e3:.2f} | {times['annotate+score'] * 1e3:.2f} | "
                     f"{annotate:+.0%} | {both:+.0%} | {'yes' if both <= TARGET_OVERHEAD else 'no'} |")
    print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"env": env_id, "env_kwargs": env_kwargs, "threads": args.threads, "device": args.device, "rounds": args.rounds,
                       "lam_parameters": sum(p.numel() for p in lam.parameters()), "rows_ms": figures}, handle, indent=2)
        markdown = os.path.splitext(args.json)[0] + ".md"
        with open(markdown, "w") as handle:
            handle.write("\n".join(lines) + "\n")

if __name__ == "__main__":
    main()
