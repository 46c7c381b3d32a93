"""Success rate of the scripted experts over seeded episodes, for any latent_gym task id.

    MUJOCO_GL=egl python benchmarks/expert_success.py                      # every id, 50 episodes, human style
    python benchmarks/expert_success.py --ids latent_gym/FrankaLiftCube-v0 --episodes 10 --noise 0 0.1
    python benchmarks/expert_success.py --suite franka --style both        # every Franka id, both styles

Episode ``i`` uses env seed ``--seed + i`` and the same expert noise seed, so reruns repeat
exactly. Observations are state vectors (the experts read privileged state, pixels are not
needed). Prints a Markdown table and writes it to ``benchmarks/results/expert_success.md``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from env_throughput import _row, _table  # noqa: E402  (same folder; this runs as a script)
from tqdm import tqdm  # noqa: E402

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.config_checks import check_int  # noqa: E402
from latent_gym.data.policies import seed_expert  # noqa: E402
from latent_gym.envs import make_expert  # noqa: E402
from latent_gym.latent_envs import task_ids  # noqa: E402
from latent_gym.provenance import command_line  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "expert_success.md"


STYLE_CHOICES = {"human": ("human",), "fast": ("fast",), "both": ("human", "fast")}


@dataclass
class Args:
    """Success rate of the scripted experts over seeded episodes, for any latent_gym task id."""

    ids: tuple[str, ...] = ()
    """Env ids (none given: every registered latent_gym task id)."""
    suite: Literal["franka", "aloha"] | None = None
    """Only the ids of one robot's tasks (None: both robots)."""
    style: Literal["human", "fast", "both"] = "human"
    """Expert pace(s) to run."""
    episodes: int = 50
    """Seeded episodes per id and noise level."""
    noise: tuple[float, ...] = (0.0,)
    """Expert action-noise std(s)."""
    seed: int = 0
    """Seed of the first episode (episode i uses seed + i)."""
    output: Path = RESULTS
    """Markdown file for the table."""

    def __post_init__(self) -> None:
        check_int("episodes", self.episodes)
        if any(not math.isfinite(n) or n < 0 for n in self.noise):
            raise ValueError(f"noise must be finite numbers >= 0, got {self.noise!r}")
        unknown = [i for i in self.ids if i not in gym.registry]
        if unknown:
            raise ValueError(f"unknown env ids {unknown!r}; registered latent_gym ids: {task_ids()}")


def run_episodes(
    env_id: str, episodes: int, noise: float, seed: int, style: str = "human", obs_type: str = "state"
) -> dict[str, float]:
    """Success rate and episode lengths of the ``style`` expert on ``env_id``."""
    env = gym.make(env_id, obs_type=obs_type)
    successes, lengths = [], []
    start = time.perf_counter()
    try:
        for episode in tqdm(range(episodes), desc=f"{env_id} {style} noise={noise:g}", unit="ep", leave=False):
            obs, info = env.reset(seed=seed + episode)
            # Seeds its action noise (and a human-style expert's pacing).
            expert = seed_expert(make_expert(env, noise=noise, style=style), seed + episode)
            steps, done = 0, False
            while not done:
                obs, _, terminated, truncated, info = env.step(expert(obs))
                steps += 1
                done = terminated or truncated
            successes.append(bool(info.get("is_success", False)))
            lengths.append(steps)
    finally:
        env.close()
    successes_arr, lengths_arr = np.array(successes), np.array(lengths)
    return {
        "success": float(successes_arr.mean()),
        "mean_steps": float(lengths_arr.mean()),
        "mean_steps_success": float(lengths_arr[successes_arr].mean()) if successes_arr.any() else float("nan"),
        "seconds": time.perf_counter() - start,
    }


def main(args: Args) -> int:
    ids = list(args.ids) or task_ids()
    if args.suite:
        prefix = f"latent_gym/{args.suite.capitalize()}"
        ids = [env_id for env_id in ids if env_id.startswith(prefix)]

    rows = []
    for env_id in ids:
        for style in STYLE_CHOICES[args.style]:
            for noise in args.noise:
                result = run_episodes(env_id, args.episodes, noise, args.seed, style)
                rows.append([
                    env_id, style, f"{noise:g}", str(args.episodes), f"{100 * result['success']:.0f}%",
                    f"{result['mean_steps']:.1f}", f"{result['mean_steps_success']:.1f}", f"{result['seconds']:.0f}",
                ])  # fmt: skip
                print(_row(rows[-1]), flush=True)
    header = ["env", "style", "noise", "episodes", "success", "mean steps", "mean steps (successes)", "wall s"]
    table = _table(header, rows)
    print("\n" + table)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(f"# Scripted expert success\n\n`{command_line()}` (seeds {args.seed}..)\n\n{table}\n")
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("expert_success.py", lambda: main(parsed)))
