"""Scripted-expert success over a named suite's fixed seeds (is every setting still solvable?).

    MUJOCO_GL=egl python benchmarks/suite_expert_success.py --suite aloha-8-hard --seeds 5
    python benchmarks/suite_expert_success.py --suite franka-10-plus --seeds 3 --labels layout=3 robot_init=3

Runs each entry of ``latent_gym.suites.get_suite(--suite)`` on its first ``--seeds`` evaluation
seeds with the task's scripted expert (``--style``, no action noise) and state observations: the
experts read privileged state, so the purely visual axes cannot change their result, while
``layout`` and ``robot_init`` can. Prints a Markdown table (success and mean episode length per
entry) and writes it to ``benchmarks/results/suite_expert_success_<suite>.md``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from env_throughput import _table  # noqa: E402  (same folder; this runs as a script)
from tqdm import tqdm  # noqa: E402

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.config_checks import check_int  # noqa: E402
from latent_gym.envs import make_expert  # noqa: E402
from latent_gym.provenance import command_line  # noqa: E402
from latent_gym.suites import SuiteEntry, get_suite, list_suites  # noqa: E402

RESULTS = Path(__file__).parent / "results"


@dataclass
class Args:
    """Scripted-expert success over a named suite's fixed seeds (is every setting still solvable?)."""

    suite: str
    """Suite name (one of latent_gym.suites.list_suites())."""
    seeds: int = 5
    """Evaluation seeds per entry (the first N of its list)."""
    style: Literal["human", "fast"] = "human"
    """Expert style."""
    labels: tuple[str, ...] = ()
    """Only entries with these labels, e.g. layout=3 default (none given: every entry)."""
    ids: tuple[str, ...] = ()
    """Only entries of these env ids (none given: every entry)."""
    output: Path | None = None
    """Markdown file (None: benchmarks/results/suite_expert_success_<suite>.md)."""

    def __post_init__(self) -> None:
        check_int("seeds", self.seeds)
        if self.suite not in list_suites():
            raise ValueError(f"suite must be one of {list_suites()}, got {self.suite!r}")
        if not self.entries():
            raise ValueError(f"no entry of {self.suite} matches labels={list(self.labels)} ids={list(self.ids)}")

    def entries(self) -> list[SuiteEntry]:
        """The suite's entries that --labels and --ids select."""
        return [
            e for e in get_suite(self.suite).entries
            if (not self.labels or e.label in self.labels) and (not self.ids or e.env_id in self.ids)
        ]  # fmt: skip


def run_entry(entry: SuiteEntry, seeds: int, style: str) -> tuple[float, float, float]:
    """(success rate, mean episode length, wall seconds) of the expert on the entry's first ``seeds`` seeds."""
    env = entry.make(obs_type="state")
    successes, lengths = [], []
    start = time.perf_counter()
    try:
        for seed in entry.seeds[:seeds]:
            obs, _ = env.reset(seed=seed)
            expert = make_expert(env, style=style)
            expert.reset(seed=seed)
            steps, success = 0, False
            while True:
                obs, _, terminated, truncated, info = env.step(expert(obs))
                steps += 1
                success = success or bool(info["is_success"])
                if terminated or truncated:
                    break
            successes.append(success)
            lengths.append(steps)
    finally:
        env.close()
    return float(np.mean(successes)), float(np.mean(lengths)), time.perf_counter() - start


def main(args: Args) -> int:
    entries = args.entries()
    rows = []
    for entry in tqdm(entries, desc=args.suite, unit="entry"):
        success, length, seconds = run_entry(entry, args.seeds, args.style)
        rows.append([entry.env_id, entry.label, f"{100 * success:.0f}%", f"{length:.1f}", f"{seconds:.0f}"])
    table = _table(["env", "setting", "success", "mean steps", "wall s"], rows)
    seeds = f"{entries[0].seeds[0]}..{entries[0].seeds[min(args.seeds, len(entries[0].seeds)) - 1]}"
    report = f"# Expert success on {args.suite}\n\n`{command_line()}` ({args.style} expert, no noise, seeds {seeds})\n\n{table}\n"
    print(report)
    output = args.output or RESULTS / f"suite_expert_success_{args.suite}.md"
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(report)
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("suite_expert_success.py", lambda: main(parsed)))
