"""Evaluation results: per-episode records, aggregates with a Wilson interval, ``eval_info.json`` and ``report.md``.

``eval_info.json`` has LeRobot's shape (``per_episode``, ``aggregated``, ``video_paths``) plus
what was evaluated (``env_id``, ``env_kwargs``, ``agent``) and how fast (``env_steps_per_s``).
Success rates are percentages, as LeRobot's ``pc_success``; ``pc_success_ci95`` is the 95 %
Wilson score interval, which stays inside [0, 100] and is not degenerate at 0 or 100 %.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from latent_gym.atomic_files import write_files_together

Z_95 = 1.959963984540054
"""Standard normal quantile of a two-sided 95 % interval."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a success probability, as fractions in [0, 1]; (0, 1) for ``n == 0``."""
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes!r}, n={n!r}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends where rounding would miss them
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluated episode."""

    episode_ix: int
    """Index of the episode in the task's seed list."""
    seed: int
    """The seed its sub-env was reset with."""
    success: bool
    """``info["is_success"]`` was true at some step."""
    sum_reward: float
    """Sum of the step rewards."""
    max_reward: float
    """Largest step reward."""
    length: int
    """Steps taken (the last one terminated or truncated the episode)."""
    instruction: str = ""
    """``info["instruction"]`` at reset ('' when the env gives none)."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "episode_ix": self.episode_ix,
            "seed": self.seed,
            "success": self.success,
            "sum_reward": self.sum_reward,
            "max_reward": self.max_reward,
            "length": self.length,
            "instruction": self.instruction,
        }


def _aggregate(episodes: Sequence[EpisodeResult], eval_s: float) -> dict[str, Any]:
    n = len(episodes)
    successes = sum(e.success for e in episodes)
    low, high = wilson_interval(successes, n)
    steps = sum(e.length for e in episodes)
    mean = (lambda values: sum(values) / n) if n else (lambda values: float("nan"))
    return {
        "pc_success": 100.0 * successes / n if n else float("nan"),
        "pc_success_ci95": [100.0 * low, 100.0 * high],
        "n_success": successes,
        "n_episodes": n,
        "avg_sum_reward": mean([e.sum_reward for e in episodes]),
        "avg_max_reward": mean([e.max_reward for e in episodes]),
        "avg_length": mean([e.length for e in episodes]),
        "env_steps": steps,
        "env_steps_per_s": steps / eval_s if eval_s > 0 else float("nan"),
        "eval_s": eval_s,
        "eval_ep_s": eval_s / n if n else float("nan"),
    }


def _json_safe(value):
    """JSON-writable copy: NaN -> None, unknown objects -> repr (env kwargs may hold configs)."""
    if isinstance(value, float):
        return None if math.isnan(value) or math.isinf(value) else value
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if hasattr(value, "item"):  # numpy scalars
        return _json_safe(value.item())
    return repr(value)


@dataclass(frozen=True)
class EvalResult:
    """The closed-loop evaluation of one agent on one task setting."""

    env_id: str
    """The evaluated Gymnasium id."""
    env_kwargs: Mapping[str, Any]
    """The ``gym.make`` kwargs every sub-env was made with."""
    episodes: tuple[EpisodeResult, ...]
    """Per-episode results, in seed-list order."""
    eval_s: float
    """Wall-clock seconds of the rollouts (vector env start and file writing excluded)."""
    agent: Mapping[str, Any] = field(default_factory=dict)
    """What was evaluated (``class`` and whatever the caller added, e.g. the policy folder)."""
    label: str = "default"
    """The task setting (a suite entry's label)."""
    num_envs: int = 1
    """Sub-envs the episodes ran in."""
    vectorization_mode: str = "sync"
    """``"sync"`` or ``"async"``."""
    video_paths: tuple[str, ...] = ()
    """MP4 files of the first episodes, in episode order."""
    contact_sheet: str | None = None
    """PNG of a few frames of each filmed episode (beside the videos), if any was filmed."""

    @property
    def aggregated(self) -> dict[str, Any]:
        """LeRobot's ``aggregated`` block plus the interval, counts and env steps per second."""
        return _aggregate(self.episodes, self.eval_s)

    @property
    def pc_success(self) -> float:
        """Success rate in percent."""
        return self.aggregated["pc_success"]

    @property
    def env_steps_per_s(self) -> float:
        """Steps of the evaluated episodes per wall-clock second."""
        return self.aggregated["env_steps_per_s"]

    def eval_info(self) -> dict[str, Any]:
        """The ``eval_info.json`` document."""
        return _json_safe(
            {
                "env_id": self.env_id,
                "label": self.label,
                "env_kwargs": dict(self.env_kwargs),
                "agent": dict(self.agent),
                "num_envs": self.num_envs,
                "vectorization_mode": self.vectorization_mode,
                "per_episode": [episode.as_dict() for episode in self.episodes],
                "aggregated": self.aggregated,
                "video_paths": list(self.video_paths),
                "contact_sheet": self.contact_sheet,
            }
        )

    def report(self) -> str:
        """``report.md``: the aggregate, then one row per episode."""
        lines = [
            f"# Evaluation of {self.agent.get('class', 'an agent')} on {self.env_id}",
            "",
            summary_table([self]),
            "",
            "| episode | seed | success | sum reward | max reward | length |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        lines += [
            f"| {e.episode_ix} | {e.seed} | {'yes' if e.success else 'no'} | {e.sum_reward:.3f} | {e.max_reward:.3f} | {e.length} |"
            for e in self.episodes
        ]
        return "\n".join(lines + self._videos_section()) + "\n"

    def _videos_section(self) -> list[str]:
        """Links to the contact sheet and the MP4s, relative to the report (they sit in its ``videos/``)."""
        if not self.video_paths:
            return []
        lines = ["", "## Videos", ""]
        if self.contact_sheet:
            lines += [f"![contact sheet]({_beside_report(self.contact_sheet)})", ""]
        by_index = {e.episode_ix: e for e in self.episodes}
        for path in self.video_paths:
            number = re.search(r"(\d+)\.mp4$", path)  # eval_episode_<index>.mp4
            e = by_index.get(int(number.group(1))) if number else None
            what = f"episode {e.episode_ix} (seed {e.seed}, {'success' if e.success else 'failure'})" if e else Path(path).name
            lines.append(f"- [{what}]({_beside_report(path)})")
        return lines

    def write(self, out: str | Path) -> Path:
        """Write ``out/eval_info.json`` and ``out/report.md`` together; returns the JSON's path."""
        out = Path(out)
        return _write_pair(out, self.eval_info(), self.report())


def _beside_report(path: str) -> str:
    """A file of the evaluation's ``videos/`` folder as a link from its ``report.md``."""
    return f"{Path(path).parent.name}/{Path(path).name}"


def _write_pair(out: Path, info: dict, report: str) -> Path:
    info_path, report_path = out / "eval_info.json", out / "report.md"
    write_files_together(
        {
            report_path: lambda path: path.write_text(report),
            info_path: lambda path: path.write_text(json.dumps(info, indent=2) + "\n"),  # last: readers check it
        }
    )
    return info_path


def _percent(value: float) -> str:
    return "n/a" if value != value else f"{value:.1f}"


def summary_table(results: Sequence[EvalResult], overall: Mapping[str, Any] | None = None) -> str:
    """Markdown table, one row per task result (and an ``overall`` row when given)."""
    rows = [
        "| task | setting | episodes | success % | 95 % CI | avg sum reward | avg max reward | env steps/s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def row(task: str, setting: str, agg: Mapping[str, Any]) -> str:
        low, high = agg["pc_success_ci95"]
        return (
            f"| {task} | {setting} | {agg['n_episodes']} | {_percent(agg['pc_success'])} | {low:.1f}-{high:.1f} | "
            f"{agg['avg_sum_reward']:.3f} | {agg['avg_max_reward']:.3f} | {agg['env_steps_per_s']:.1f} |"
        )

    rows += [row(r.env_id, r.label, r.aggregated) for r in results]
    if overall is not None:
        rows.append(row("**overall**", "", overall))
    return "\n".join(rows)


def task_folder(env_id: str, label: str) -> str:
    """A file-system-safe folder name for one task setting (``FrankaLiftCube-v0``, ``FrankaLiftCube-v0__light-2``)."""
    base = env_id.rsplit("/", 1)[-1].split(":")[-1]
    name = base if label == "default" else f"{base}__{label}"
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-")


@dataclass(frozen=True)
class MultiEvalResult:
    """One agent evaluated on several task settings (a suite, or a list of env ids)."""

    results: tuple[EvalResult, ...]
    """One result per task setting, in order."""
    suite: str | None = None
    """The suite's name, if one was evaluated."""

    @property
    def aggregated(self) -> dict[str, Any]:
        """Every episode pooled (``pc_success`` over all episodes), plus the mean of the per-task rates."""
        episodes = [e for r in self.results for e in r.episodes]
        overall = _aggregate(episodes, sum(r.eval_s for r in self.results))
        overall["avg_task_pc_success"] = sum(r.pc_success for r in self.results) / len(self.results)
        overall["n_tasks"] = len(self.results)
        return overall

    def eval_info(self) -> dict[str, Any]:
        """The overall ``eval_info.json``: ``per_task`` (each task's document) and ``overall``."""
        return _json_safe(
            {
                "suite": self.suite,
                "agent": dict(self.results[0].agent) if self.results else {},
                "per_task": [
                    {"task_group": r.env_id, "task_id": r.label, "folder": task_folder(r.env_id, r.label), **r.eval_info()}
                    for r in self.results
                ],
                "overall": self.aggregated,
                "video_paths": [path for r in self.results for path in r.video_paths],
            }
        )

    def report(self) -> str:
        """``report.md``: one row per task setting and the overall row."""
        what = f"suite {self.suite}" if self.suite else f"{len(self.results)} tasks"
        agent = self.results[0].agent.get("class", "an agent") if self.results else "an agent"
        overall = self.aggregated
        text = (
            f"# Evaluation of {agent} on {what}\n\n{summary_table(self.results, overall)}\n\n"
            f"Mean of the per-task success rates: {_percent(overall['avg_task_pc_success'])} %.\n"
        )
        sheets = [r for r in self.results if r.contact_sheet]
        if sheets:  # each task's sheet sits in its folder's videos/
            text += "\n## Videos\n\n" + "".join(
                f"- [{r.env_id} ({r.label})]({task_folder(r.env_id, r.label)}/{_beside_report(r.contact_sheet)}): "
                f"contact sheet, {len(r.video_paths)} MP4(s) in {task_folder(r.env_id, r.label)}/videos/\n"
                for r in sheets
            )
        return text

    def write(self, out: str | Path) -> Path:
        """Write ``out/<task>/eval_info.json`` + ``report.md`` per task, then the overall pair; returns its JSON's path."""
        out = Path(out)
        for result in self.results:
            result.write(out / task_folder(result.env_id, result.label))
        return self.write_overall(out)

    def write_overall(self, out: str | Path) -> Path:
        """Write only the overall ``out/eval_info.json`` and ``out/report.md``; returns the JSON's path."""
        return _write_pair(Path(out), self.eval_info(), self.report())
