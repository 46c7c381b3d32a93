"""The docs' task and perturbation tables (docs/tasks.md), written from the code and the expert-success results.

    python benchmarks/task_table.py                  # prints both Markdown tables
    python benchmarks/task_table.py --write-readme   # also puts the task table into docs/tasks.md

Task table: every registered latent_gym task id with its canonical instruction
(``instructions[0]``), the number of paraphrases, its horizon (``max_episode_steps``) and the mean
episode length of its human-style scripted expert without noise, read from the tables in
``benchmarks/results/expert_success*.md`` (rows whose ``style`` column says ``human`` and whose
``noise`` is 0; the file that gave each figure is named under the table). Perturbation table:
:func:`latent_gym.envs.perturbations.describe_level` for every axis and level.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
from env_throughput import _table  # noqa: E402  (same folder; this runs as a script)

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.envs.perturbations import AXES, MAX_LEVEL, describe_level  # noqa: E402
from latent_gym.latent_envs import task_ids  # noqa: E402

RESULTS = Path(__file__).parent / "results"


@dataclass
class Args:
    """The docs' task and perturbation tables (docs/tasks.md), written from the code and the expert-success results."""

    write_readme: bool = False
    """Also replace the task table in docs/tasks.md."""


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def human_episode_lengths(results: Path = RESULTS) -> dict[str, tuple[str, str]]:
    """env id -> (mean steps of the noise-free human-style expert, results file name)."""
    found: dict[str, tuple[str, str]] = {}
    for path in sorted(results.glob("expert_success*.md")):
        header: list[str] | None = None
        for line in path.read_text().splitlines():
            if not line.startswith("|"):
                header = None
                continue
            cells = _cells(line)
            if header is None:
                header = [c.lower() for c in cells]
                continue
            if set("".join(cells)) <= set("-: "):
                continue
            row = dict(zip(header, cells))
            env = row.get("env", "")
            steps = row.get("mean steps")
            if row.get("style") != "human" or steps is None or not re.fullmatch(r"0(\.0*)?", row.get("noise", "0")):
                continue
            env_id = env if env.startswith("latent_gym/") else f"latent_gym/{env}"
            found[env_id] = (steps, path.name)
    return found


def task_table() -> str:
    lengths = human_episode_lengths()
    rows, sources = [], set()
    for env_id in task_ids():
        spec = gym.spec(env_id)
        cls = gym.envs.registration.load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
        instructions = getattr(cls, "instructions", ())
        steps, source = lengths.get(env_id, ("not measured", ""))
        sources.add(source)
        rows.append(
            [
                f"`{env_id}`",
                instructions[0] if instructions else "(none)",
                str(len(instructions) - 1),
                str(spec.max_episode_steps),
                steps,
            ]
        )
    table = _table(["id", "instruction", "paraphrases", "horizon", "mean human-style episode (steps)"], rows)
    named = ", ".join(f"`benchmarks/results/{s}`" for s in sorted(sources) if s)
    notes = [f"Episode lengths from {named}."] if named else []
    if "" in sources:
        notes.append(
            '"not measured": no human-style, noise-0 row for the task in those files yet '
            "(`python benchmarks/expert_success.py --style human --ids ...` writes one)."
        )
    return table + "".join(f"\n\n{note}" for note in notes)


def perturbation_table() -> str:
    rows = [[f"`{axis}`"] + [describe_level(axis, level) for level in range(1, MAX_LEVEL + 1)] for axis in AXES]
    return _table(["axis"] + [f"level {level}" for level in range(1, MAX_LEVEL + 1)], rows)


README = Path(__file__).parent.parent / "docs" / "tasks.md"
README_SECTION = "## Task table"
README_TABLE_START = "`benchmarks/results/expert_success*.md`):\n\n"
README_NEXT = "\n## "


def write_readme(table: str, readme: Path = README) -> None:
    """Replace the task table under docs/tasks.md's "## Task table" (up to the next ``## `` heading or the end)."""
    text = readme.read_text()
    section = text.index(README_SECTION)
    start = text.index(README_TABLE_START, section) + len(README_TABLE_START)
    end = text.find(README_NEXT, start) + 1 or len(text)
    readme.write_text(text[:start] + table + "\n\n" + text[end:])


def main(args: Args) -> int:
    table = task_table()
    print(table)
    print()
    print(perturbation_table())
    if args.write_readme:
        write_readme(table)
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("task_table.py", lambda: main(parsed)))
