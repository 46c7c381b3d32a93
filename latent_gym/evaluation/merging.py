"""``merge_shards``: the folders of a sharded evaluation pooled into the unsharded run's results.

    latent-gym eval-policy --policy P --suite franka-10 --out runs/eval.0 --shard 0/2   # on one machine
    latent-gym eval-policy --policy P --suite franka-10 --out runs/eval.1 --shard 1/2   # on another
    latent-gym eval-merge runs/eval.0 runs/eval.1 --out runs/eval

A shard ``I/N`` ran the episodes ``k`` of every task's seed list with ``k mod N == I`` and recorded
the whole list, so the merge puts every episode back at its index: the merged ``eval_info.json``
holds the unsharded run's seeds and per-episode results in the unsharded order. ``eval_s`` is the
shards' seconds summed (so ``env_steps_per_s`` is one process's rate); the videos are copied into
the merged folder (the shards filmed the episodes the unsharded run films), each shard's contact
sheet stays in its folder. Shards of different evaluations are refused, naming what differs: the
agent (the policy's weights, how its chunks run), the suite, the tasks and their settings, env
kwargs, seed lists, sync or async sub-envs; so are overlapping and missing shards. Where each shard
ran (its ``device``, its policy folder's path when the weights' sha256 is recorded) and how many
sub-envs it stepped may differ: per-episode results depend on neither.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from latent_gym.evaluation.results import EvalResult, MultiEvalResult, read_eval, task_folder

PLACE_KEYS = ("device",)
"""Agent entries that say where a shard ran, not what it ran: they may differ between shards."""


def _agent_identity(agent: Mapping[str, Any]) -> dict[str, Any]:
    """The agent description shards must share: without where it ran (and without the policy's path once its weights are hashed)."""
    ignored = set(PLACE_KEYS) | ({"policy"} if agent.get("weights_sha256") else set())
    return {key: value for key, value in agent.items() if key not in ignored}


def _settings(result: MultiEvalResult) -> dict[str, Any]:
    """What two shards of one evaluation agree on, named as the refusal names it."""
    first = result.results[0]
    settings: dict[str, Any] = {
        "agent": _agent_identity(first.agent),
        "suite": result.suite,
        "layout (one env or task folders)": "task folders" if result.task_folders else "one env",
        "shard count": first.shard.shard.count,
        "tasks": [f"{r.env_id} ({r.label})" for r in result.results],
    }
    for r in result.results:
        name = f"{r.env_id} ({r.label})"
        settings[f"{name} env_kwargs"] = dict(r.env_kwargs)
        settings[f"{name} seed list"] = list(r.shard.all_seeds)
        settings[f"{name} vectorization_mode"] = r.vectorization_mode  # not num_envs: a shard makes at most its episode count
    return settings


def _differences(first: dict[str, Any], other: dict[str, Any]) -> list[str]:
    differences = [f"{key}: {first.get(key)!r} vs {other.get(key)!r}" for key in first if first.get(key) != other.get(key)]
    return differences or [f"{key}: {other[key]!r}" for key in other if key not in first]


def _read_shards(folders: Sequence[Path]) -> list[MultiEvalResult]:
    shards = []
    for folder in folders:
        if not folder.is_dir():
            raise FileNotFoundError(f"shard folder {folder} does not exist")
        result = read_eval(folder)
        if result.results[0].shard is None:
            raise ValueError(f"{folder} is not a shard: it evaluated every seed (eval-policy --shard I/N writes shards)")
        shards.append(result)
    return shards


def _check_one_evaluation(folders: Sequence[Path], shards: Sequence[MultiEvalResult]) -> None:
    """Refuse shards of different evaluations, two copies of one shard, and missing shards."""
    reference = _settings(shards[0])
    for folder, shard in zip(folders[1:], shards[1:]):
        if differences := _differences(reference, _settings(shard)):
            raise ValueError(f"{folder} is not a shard of the evaluation in {folders[0]}: {'; '.join(differences)}")
    count = shards[0].results[0].shard.shard.count
    seen: dict[int, Path] = {}
    for folder, shard in zip(folders, shards):
        index = shard.results[0].shard.shard.index
        if index in seen:
            raise ValueError(
                f"{seen[index]} and {folder} are both shard {index}/{count}: their episodes overlap; pass each shard once"
            )
        seen[index] = folder
    if missing := [f"{index}/{count}" for index in range(count) if index not in seen]:
        raise ValueError(f"shard(s) {', '.join(missing)} missing: pass the folders of all {count} shards of the evaluation")


def _merged_task(parts: Sequence[EvalResult], folders: Sequence[Path], task_out: Path, final_task_out: Path) -> EvalResult:
    """One task's shards as one result; their videos copied to ``task_out/videos`` (named as they will be under ``final_task_out``)."""
    episodes = sorted((e for part in parts for e in part.episodes), key=lambda e: e.episode_ix)
    all_seeds = parts[0].shard.all_seeds
    if [e.episode_ix for e in episodes] != list(range(len(all_seeds))) or [e.seed for e in episodes] != list(all_seeds):
        raise ValueError(
            f"the shards of {parts[0].env_id} ({parts[0].label}) do not hold each of its {len(all_seeds)} seeds once: "
            f"got episodes {[e.episode_ix for e in episodes]}"
        )
    videos = []
    for part, folder in zip(parts, folders):
        for path in part.video_paths:
            # Found by name in the shard's own videos/ folder: the recorded path may be relative to another cwd.
            source = folder / "videos" / Path(path).name
            if not source.is_file():
                raise FileNotFoundError(f"video {source} of shard {folder} is missing")
            (task_out / "videos").mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, task_out / "videos" / source.name)
            videos.append(final_task_out / "videos" / source.name)
    videos.sort(key=lambda path: int(path.stem.rsplit("_", 1)[-1]))  # eval_episode_<number>.mp4, in episode order
    devices = list(dict.fromkeys(str(part.agent.get("device")) for part in parts if "device" in part.agent))
    agent = {**parts[0].agent, **({"device": ", ".join(devices)} if devices else {})}
    return replace(
        parts[0],
        episodes=tuple(episodes),
        eval_s=sum(part.eval_s for part in parts),
        agent=agent,
        video_paths=tuple(str(path) for path in videos),
        num_envs=max(part.num_envs for part in parts),
        contact_sheet=None,
        shard=None,
    )


def merge_shards(folders: Sequence[str | os.PathLike], out: str | os.PathLike) -> MultiEvalResult:
    """Pool the folders of a sharded evaluation (``evaluate(..., shard=...)``, ``eval-policy --shard``) into ``out``.

    Writes what the unsharded evaluation writes (``eval_info.json``, ``report.md``, a folder per task
    for a suite) and returns its result. Checks everything before writing anything, and writes to a
    staging folder renamed into place: a refusal or a failure leaves ``out`` as it was. ``out`` must
    not exist or be an empty folder.
    """
    folders = [Path(folder) for folder in folders]
    out = Path(out)
    if not folders:
        raise ValueError("eval-merge needs the folders of the shards to merge")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"merge output {out} already exists and is not an empty folder; choose a new --out")
    if out.resolve() in {folder.resolve() for folder in folders}:
        raise ValueError(f"--out {out} is one of the shards; choose a new folder")
    shards = _read_shards(folders)
    _check_one_evaluation(folders, shards)
    staging = out.with_name(f".{out.name}.merging.{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    try:
        tasks = []
        for position, first in enumerate(shards[0].results):
            where = task_folder(first.env_id, first.label) if shards[0].task_folders else "."
            parts = [shard.results[position] for shard in shards]
            tasks.append(_merged_task(parts, [folder / where for folder in folders], staging / where, out / where))
        merged = MultiEvalResult(tuple(tasks), shards[0].suite, shards[0].task_folders, tuple(str(folder) for folder in folders))
        merged.write(staging)
        if out.exists():
            out.rmdir()
        os.rename(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return merged
