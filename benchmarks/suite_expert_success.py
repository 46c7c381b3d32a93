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

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from env_throughput import _table  # noqa: E402  (same folder; this runs as a script)
from tqdm import tqdm  # noqa: E402

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.envs import make_expert  # noqa: E402
from latent_gym.suites import SuiteEntry, get_suite, list_suites  # noqa: E402

RESULTS = Path(__file__).parent / "results"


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", required=True, choices=list_suites(), help="suite name")
    parser.add_argument("--seeds", type=int, default=5, help="evaluation seeds per entry (the first N of its list)")
    parser.add_argument("--style", default="human", choices=["human", "fast"], help="expert style")
    parser.add_argument("--labels", nargs="*", help="only entries with these labels (e.g. layout=3 default)")
    parser.add_argument("--ids", nargs="*", help="only these env ids")
    parser.add_argument(
        "--output", type=Path, default=None, help="Markdown file (default results/suite_expert_success_<suite>.md)"
    )
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    suite = get_suite(args.suite)
    entries = [
        e for e in suite.entries
        if (not args.labels or e.label in args.labels) and (not args.ids or e.env_id in args.ids)
    ]  # fmt: skip
    if not entries:
        parser.error(f"no entry of {args.suite} matches labels={args.labels} ids={args.ids}")
    rows = []
    for entry in tqdm(entries, desc=args.suite, unit="entry"):
        success, length, seconds = run_entry(entry, args.seeds, args.style)
        rows.append([entry.env_id, entry.label, f"{100 * success:.0f}%", f"{length:.1f}", f"{seconds:.0f}"])
    table = _table(["env", "setting", "success", "mean steps", "wall s"], rows)
    command = "python benchmarks/suite_expert_success.py " + " ".join(argv)
    seeds = f"{entries[0].seeds[0]}..{entries[0].seeds[min(args.seeds, len(entries[0].seeds)) - 1]}"
    report = f"# Expert success on {args.suite}\n\n`{command}` ({args.style} expert, no noise, seeds {seeds})\n\n{table}\n"
    print(report)
    output = args.output or RESULTS / f"suite_expert_success_{args.suite}.md"
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
