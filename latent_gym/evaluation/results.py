"""Evaluation results: per-episode records, aggregates with a Wilson interval, ``eval_info.json`` and ``report.md``.

``eval_info.json`` is the file ``lerobot-eval`` writes (LeRobot 0.4-0.6, ``eval_policy_all``), for
one env as for a suite, with everything latent_gym adds under one ``latent_gym`` key::

    per_task    [{"task_group": env id, "task_id": int,
                  "metrics": {"sum_rewards": [...], "max_rewards": [...], "successes": [...], "video_paths": [...]}}]
    per_group   {env id: {"avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes", "video_paths"}}
    overall     {"avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes", "eval_s", "eval_ep_s", "video_paths"}
    latent_gym  {"suite", "agent", "shard", "merged_from",
                 "per_task": one entry per task, parallel to per_task: its setting, per-episode seeds,
                             lengths and instructions, and every aggregate (Wilson interval, env steps/s, ...),
                 "per_group", "overall": the aggregates LeRobot's blocks lack}

``task_group`` is the env id; ``task_id`` is the index of the task setting among its env id's
settings in the evaluated list: 0 for a single env; in a suite, the env's first setting (the
default, where the suite has one) is 0 and its perturbation settings follow in order. Success
rates are percentages, as LeRobot's ``pc_success``; ``pc_success_ci95`` is the 95 % Wilson score
interval, which stays inside [0, 100] and is not degenerate at 0 or 100 %. A value that is
undefined (the rate of no episodes) is written as null: the file never holds NaN. :func:`read_eval`
reads an evaluation back as result objects, from this layout and from the one latent_gym wrote
before it (``per_episode`` and ``aggregated`` per env).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from latent_gym.atomic_files import write_files_together
from latent_gym.evaluation.seeds import EvalShard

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
    """The evaluated Gymnasium id (LeRobot's ``task_group``)."""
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
    task_id: int = 0
    """LeRobot's ``task_id``: the index of this setting among its env id's settings in the evaluated list."""
    shard: EvalShard | None = None
    """The part of the task's seed list this run evaluated (None: all of it); episodes keep their index in the whole list."""

    @property
    def aggregated(self) -> dict[str, Any]:
        """The episodes' aggregates: LeRobot's (``pc_success``, ``avg_sum_reward``, ...) plus the interval, counts and env steps per second."""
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
        """The ``eval_info.json`` document of this task alone (its ``folder`` is null: the files sit in the folder itself)."""
        return MultiEvalResult((self,), task_folders=False).eval_info()

    def report(self) -> str:
        """``report.md``: the aggregate, then one row per episode."""
        shard = f" (shard {self.shard.shard} of its seeds)" if self.shard is not None else ""
        lines = [
            f"# Evaluation of {self.agent.get('class', 'an agent')} on {self.env_id}{shard}",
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
        return _write_pair(Path(out), self.eval_info(), self.report())


def _beside_report(path: str) -> str:
    """A file of the evaluation's ``videos/`` folder as a link from its ``report.md``."""
    return f"{Path(path).parent.name}/{Path(path).name}"


def _write_pair(out: Path, info: dict, report: str) -> Path:
    info_path, report_path = out / "eval_info.json", out / "report.md"
    text = json.dumps(info, indent=2, allow_nan=False) + "\n"  # NaN is not JSON: _json_safe wrote it as null
    write_files_together(
        {
            report_path: lambda path: path.write_text(report),
            info_path: lambda path: path.write_text(text),  # last: readers check it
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


def lerobot_task_ids(env_ids: Sequence[str]) -> list[int]:
    """LeRobot's ``task_id`` of each task setting, given their env ids in order: its index among its env id's settings."""
    seen: dict[str, int] = {}
    ids = []
    for env_id in env_ids:
        ids.append(seen.get(env_id, 0))
        seen[env_id] = ids[-1] + 1
    return ids


@dataclass(frozen=True)
class MultiEvalResult:
    """One agent evaluated on several task settings (a suite, or a list of env ids), or the one task of an ``evaluate``."""

    results: tuple[EvalResult, ...]
    """One result per task setting, in order."""
    suite: str | None = None
    """The suite's name, if one was evaluated."""
    task_folders: bool = True
    """Each task's own files sit in ``out/<task folder>/`` (:func:`~latent_gym.evaluation.evaluate_many`);
    False: one task whose files are the evaluation folder itself (:func:`~latent_gym.evaluation.evaluate`)."""
    merged_from: tuple[str, ...] = ()
    """The shard folders this result was merged from (:func:`~latent_gym.evaluation.merge_shards`), if any."""

    def __post_init__(self):
        if not self.task_folders and len(self.results) != 1:
            raise ValueError(f"an evaluation without task folders holds exactly one task, got {len(self.results)}")

    @property
    def aggregated(self) -> dict[str, Any]:
        """Every episode pooled (``pc_success`` over all episodes), plus the mean of the per-task rates."""
        episodes = [e for r in self.results for e in r.episodes]
        overall = _aggregate(episodes, sum(r.eval_s for r in self.results))
        overall["avg_task_pc_success"] = sum(r.pc_success for r in self.results) / len(self.results)
        overall["n_tasks"] = len(self.results)
        return overall

    def eval_info(self) -> dict[str, Any]:
        """The ``eval_info.json`` document: LeRobot's ``per_task``, ``per_group`` and ``overall``, and ``latent_gym``."""
        groups: dict[str, list[EvalResult]] = {}
        for result in self.results:
            groups.setdefault(result.env_id, []).append(result)
        per_group = {env_id: _pooled(members) for env_id, members in groups.items()}
        overall = self.aggregated
        videos = [path for r in self.results for path in r.video_paths]
        shard = self.results[0].shard if self.results else None
        return _json_safe(
            {
                "per_task": [
                    {
                        "task_group": r.env_id,
                        "task_id": r.task_id,
                        "metrics": {
                            "sum_rewards": [e.sum_reward for e in r.episodes],
                            "max_rewards": [e.max_reward for e in r.episodes],
                            "successes": [e.success for e in r.episodes],
                            "video_paths": list(r.video_paths),
                        },
                    }
                    for r in self.results
                ],
                "per_group": {
                    env_id: {
                        **{key: aggregate[key] for key in LEROBOT_GROUP_KEYS},
                        "video_paths": [path for r in groups[env_id] for path in r.video_paths],
                    }
                    for env_id, aggregate in per_group.items()
                },
                "overall": {**{key: overall[key] for key in LEROBOT_OVERALL_KEYS}, "video_paths": videos},
                "latent_gym": {
                    "suite": self.suite,
                    "agent": dict(self.results[0].agent) if self.results else {},
                    "shard": None if shard is None else {"index": shard.shard.index, "count": shard.shard.count},
                    "merged_from": list(self.merged_from) or None,
                    "per_task": [self._task_extras(r) for r in self.results],
                    "per_group": {
                        env_id: {key: value for key, value in aggregate.items() if key not in LEROBOT_GROUP_KEYS}
                        for env_id, aggregate in per_group.items()
                    },
                    "overall": {key: value for key, value in overall.items() if key not in LEROBOT_OVERALL_KEYS},
                },
            }
        )

    def _task_extras(self, result: EvalResult) -> dict[str, Any]:
        """What latent_gym records of one task beside LeRobot's metrics: its setting, per-episode details, aggregates."""
        return {
            "label": result.label,
            "folder": task_folder(result.env_id, result.label) if self.task_folders else None,
            "env_kwargs": dict(result.env_kwargs),
            "num_envs": result.num_envs,
            "vectorization_mode": result.vectorization_mode,
            "seeds": [e.seed for e in result.episodes],
            "lengths": [e.length for e in result.episodes],
            "instructions": [e.instruction for e in result.episodes],
            "all_seeds": None if result.shard is None else list(result.shard.all_seeds),
            "contact_sheet": result.contact_sheet,
            **result.aggregated,
        }

    def report(self) -> str:
        """``report.md``: one row per task setting and the overall row (a single task's report without task folders)."""
        if not self.task_folders:
            return self.results[0].report()
        what = f"suite {self.suite}" if self.suite else f"{len(self.results)} tasks"
        shard = self.results[0].shard
        if shard is not None:
            what += f" (shard {shard.shard} of each task's seeds)"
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
        """Write ``out/<task>/eval_info.json`` + ``report.md`` per task (with task folders), then the overall pair; returns its JSON's path."""
        out = Path(out)
        if self.task_folders:
            for result in self.results:
                result.write(out / task_folder(result.env_id, result.label))
        return self.write_overall(out)

    def write_overall(self, out: str | Path) -> Path:
        """Write only the overall ``out/eval_info.json`` and ``out/report.md``; returns the JSON's path."""
        return _write_pair(Path(out), self.eval_info(), self.report())


LEROBOT_GROUP_KEYS = ("avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes")
"""The aggregates of a ``per_group`` entry of LeRobot's ``eval_info.json`` (beside its ``video_paths``)."""
LEROBOT_OVERALL_KEYS = ("avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes", "eval_s", "eval_ep_s")
"""The aggregates of LeRobot's ``overall`` block (beside its ``video_paths``)."""


def _pooled(results: Sequence[EvalResult]) -> dict[str, Any]:
    """The aggregates of the episodes of several task results together."""
    return _aggregate([e for r in results for e in r.episodes], sum(r.eval_s for r in results))


def read_eval(source: str | Path | Mapping[str, Any]) -> MultiEvalResult:
    """The results an evaluation wrote: an eval folder, its ``eval_info.json``, or that file's parsed document.

    Reads the LeRobot layout written now (``per_task``, ``per_group``, ``overall``, ``latent_gym``) and the
    one latent_gym wrote before it (``per_episode`` and ``aggregated`` for one env; a suite's ``per_task``
    of such documents), which cached study folders and schema-1 benchmark records hold. The answer has
    one :class:`EvalResult` per task, in order, with its episodes (``results[i].episodes``) and
    aggregates (``results[i].aggregated``, ``.aggregated`` over all); ``task_folders`` is False for a
    single-env evaluation. A document of neither layout (e.g. one ``lerobot-eval`` wrote, which
    records no seeds) is a ValueError naming what it lacks.
    """
    if isinstance(source, Mapping):
        document, where = source, "the eval_info document"
    else:
        path = Path(source)
        path = path / "eval_info.json" if path.is_dir() else path
        if not path.is_file():
            raise FileNotFoundError(f"no eval_info.json at {source}: name an evaluation folder (eval-policy --out)")
        try:
            document = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{path} is not JSON: {error}") from None
        where = str(path)
    try:
        if "latent_gym" in document:
            return _from_lerobot_layout(document)
        if "per_episode" in document:
            return MultiEvalResult((_from_previous_task(document, task_id=0),), task_folders=False)
        if "per_task" in document and all("per_episode" in task for task in document["per_task"]):
            tasks = document["per_task"]
            ids = lerobot_task_ids([task["env_id"] for task in tasks])
            results = tuple(_from_previous_task(task, task_id) for task, task_id in zip(tasks, ids))
            return MultiEvalResult(results, suite=document.get("suite"))
    except (KeyError, TypeError) as error:
        raise ValueError(f"{where} is an eval_info.json with a missing or malformed entry ({error!r})") from None
    raise ValueError(
        f"{where} was not written by latent_gym's evaluation: it has no 'latent_gym' block (per-episode seeds) "
        "and no 'per_episode' list"
    )


def _episodes(seeds, successes, sum_rewards, max_rewards, lengths, instructions, positions) -> tuple[EpisodeResult, ...]:
    columns = (seeds, successes, sum_rewards, max_rewards, lengths, instructions, positions)
    if len({len(column) for column in columns}) != 1:
        raise ValueError(f"per-episode lists of different lengths: {[len(column) for column in columns]}")
    return tuple(
        EpisodeResult(int(ix), int(seed), bool(success), float(sum_reward), float(max_reward), int(length), str(text))
        for seed, success, sum_reward, max_reward, length, text, ix in zip(*columns)
    )


def _from_lerobot_layout(document: Mapping[str, Any]) -> MultiEvalResult:
    from latent_gym.data.sharding import Shard  # lazily: the data package loads torch

    extras = document["latent_gym"]
    shard = None if extras["shard"] is None else Shard(int(extras["shard"]["index"]), int(extras["shard"]["count"]))
    if len(document["per_task"]) != len(extras["per_task"]):
        raise ValueError(f"per_task has {len(document['per_task'])} tasks but latent_gym.per_task {len(extras['per_task'])}")
    results = []
    for task, more in zip(document["per_task"], extras["per_task"]):
        metrics, seeds = task["metrics"], more["seeds"]
        task_shard = None if shard is None else EvalShard(shard, tuple(more["all_seeds"]))
        where = {seed: ix for ix, seed in enumerate(task_shard.all_seeds)} if task_shard else None
        positions = [where[seed] for seed in seeds] if where else range(len(seeds))
        episodes = _episodes(
            seeds, metrics["successes"], metrics["sum_rewards"], metrics["max_rewards"], more["lengths"], more["instructions"], positions
        )  # fmt: skip
        results.append(
            EvalResult(
                env_id=task["task_group"],
                env_kwargs=more["env_kwargs"],
                episodes=episodes,
                eval_s=float(more["eval_s"]),
                agent=extras["agent"],
                label=more["label"],
                num_envs=int(more["num_envs"]),
                vectorization_mode=more["vectorization_mode"],
                video_paths=tuple(metrics["video_paths"]),
                contact_sheet=more["contact_sheet"],
                task_id=int(task["task_id"]),
                shard=task_shard,
            )
        )
    task_folders = any(more["folder"] is not None for more in extras["per_task"])
    return MultiEvalResult(tuple(results), extras["suite"], task_folders, tuple(extras["merged_from"] or ()))


def _from_previous_task(document: Mapping[str, Any], task_id: int) -> EvalResult:
    """One env's document of the previous layout (``per_episode``, ``aggregated``)."""
    names = [f.name for f in fields(EpisodeResult)]
    episodes = tuple(
        EpisodeResult(**{name: episode[name] for name in names if name in episode}) for episode in document["per_episode"]
    )
    return EvalResult(
        env_id=document["env_id"],
        env_kwargs=document.get("env_kwargs", {}),
        episodes=episodes,
        eval_s=float(document["aggregated"]["eval_s"]),
        agent=document.get("agent", {}),
        label=document.get("label", "default"),
        num_envs=int(document.get("num_envs", 1)),
        vectorization_mode=document.get("vectorization_mode", "sync"),
        video_paths=tuple(document.get("video_paths", ())),
        contact_sheet=document.get("contact_sheet"),
        task_id=task_id,
    )
