"""Deterministic sharding of episode seeds, and merging shards into one recording."""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from latent_gym.data.action_labels import one_kind
from latent_gym.data.minari_io import EPISODES_DIR, read_episode_record, recorded_episode_dirs

COLLECTION_FILE = "collection.json"
# Settings that must agree for shards to form one dataset (the shard itself may differ).
COMPATIBLE_SETTINGS = (
    "env_id",
    "task",
    "policy",
    "noise",
    "expert_style",
    "seed",
    "episodes",
    "image_size",
    "camera",
    "max_steps",
    "strip_actions",
)
# The value of a setting that older collection.json files lack (they predate it).
SETTING_DEFAULTS = {"strip_actions": False}


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count``: the episodes i with i % count == index."""

    index: int = 0
    """Which shard, 0 <= index < count."""
    count: int = 1
    """How many shards the episodes are split into."""

    def __post_init__(self):
        if not (isinstance(self.count, int) and self.count >= 1 and isinstance(self.index, int) and 0 <= self.index < self.count):
            raise ValueError(f"shard must be I/N with 0 <= I < N, got {self.index}/{self.count}")

    @classmethod
    def parse(cls, text: str) -> Shard:
        try:
            index, count = (int(part) for part in text.split("/"))
        except ValueError:
            raise ValueError(f"shard must look like I/N (e.g. 0/4), got {text!r}") from None
        return cls(index, count)

    def episode_indices(self, episodes: int) -> list[int]:
        return list(range(self.index, episodes, self.count))

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def read_collection(path: str | os.PathLike) -> dict | None:
    file = Path(path) / COLLECTION_FILE
    if not file.is_file():
        return None
    with open(file) as handle:
        return json.load(handle)


def write_collection(path: str | os.PathLike, settings: dict) -> None:
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    staging = path / f".{COLLECTION_FILE}.tmp"
    staging.write_text(json.dumps(settings, indent=2, sort_keys=True))
    os.replace(staging, path / COLLECTION_FILE)


def differing_settings(first: dict, second: dict, keys: tuple[str, ...] = COMPATIBLE_SETTINGS) -> list[str]:
    """``"key: first vs second"`` for each of ``keys`` whose values differ, in the order of ``keys``."""
    differences = []
    for key in keys:
        a, b = first.get(key, SETTING_DEFAULTS.get(key)), second.get(key, SETTING_DEFAULTS.get(key))
        if a != b:
            differences.append(f"{key}: {a!r} vs {b!r}")
    return differences


def _episode_signature(record: dict) -> tuple:
    """What must match across shards (from an episode's latent_gym.json): env, task, camera, frame shape and action space."""
    return (record["env_id"], record["task_id"], record["camera"], tuple(record["image_shape"]), record["action_space"])


def merge_recordings(shards: list[str | os.PathLike], out: str | os.PathLike, show_progress: bool = True) -> int:
    """Copy the episodes of ``shards`` into a new recording at ``out``; returns the episode count.

    Shards must agree on env, task, camera, image shape and action space, and be all
    action-labelled or all action-free (and, where they come from ``latent-gym collect``, on its
    settings, ``strip_actions`` among them). An episode present in two shards (the same
    seed) must be byte-identical; it is kept once.
    """
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"merge output {out} already exists and is not empty; choose a new --out")
    if not shards:
        raise ValueError("merge needs at least one shard")
    reference_signature, reference_dir, reference_settings = None, None, None
    plan: dict[str, Path] = {}
    reference_kind = None  # (shard, whether its episodes carry actions)
    for shard in map(Path, shards):
        if not shard.is_dir():
            raise FileNotFoundError(f"shard {shard} does not exist")
        episode_dirs = recorded_episode_dirs(shard)
        if not episode_dirs:
            raise ValueError(f"shard {shard} holds no finished episodes (no {EPISODES_DIR}/ folder with episodes)")
        records = {episode_dir: read_episode_record(episode_dir) for episode_dir in episode_dirs}
        kind = one_kind(records.items(), f"shard {shard}")
        if reference_kind is None:
            reference_kind = (shard, kind)
        elif kind != reference_kind[1]:
            labelled, action_free = (shard, reference_kind[0]) if kind else (reference_kind[0], shard)
            raise ValueError(
                f"cannot merge action-labelled and action-free shards: {labelled} has actions, {action_free} was "
                "collected with --strip-actions; merge shards of one kind"
            )
        settings = read_collection(shard)
        if settings is not None:
            if reference_settings is None:
                reference_settings = settings
            elif differences := differing_settings(reference_settings, settings):
                raise ValueError(f"shard {shard} was collected with other settings than the first: {'; '.join(differences)}")
        for episode_dir, record in records.items():
            signature = _episode_signature(record)
            if reference_signature is None:
                reference_signature, reference_dir = signature, episode_dir
            elif signature != reference_signature:
                raise ValueError(
                    f"incompatible shards: {episode_dir} has (env, task, camera, image shape, action space) "
                    f"{signature[:4]} / {signature[4]}, but {reference_dir} has {reference_signature[:4]} / {reference_signature[4]}"
                )
            if episode_dir.name in plan:
                if not _same_files(plan[episode_dir.name], episode_dir):
                    raise ValueError(
                        f"shards disagree on episode {episode_dir.name}: {plan[episode_dir.name]} and {episode_dir} differ"
                    )
                continue
            plan[episode_dir.name] = episode_dir

    staging = out.with_name(out.name + ".merging")
    shutil.rmtree(staging, ignore_errors=True)
    (staging / EPISODES_DIR).mkdir(parents=True)
    for name, source in tqdm(sorted(plan.items()), desc="merge", unit="episode", disable=not show_progress):
        shutil.copytree(source, staging / EPISODES_DIR / name)
    if reference_settings is not None:
        merged = dict(reference_settings, shard=str(Shard()), merged_from=[os.fspath(s) for s in shards])
        write_collection(staging, merged)
    if out.exists():
        out.rmdir()
    os.rename(staging, out)
    return len(plan)


def _same_files(first: Path, second: Path) -> bool:
    names = sorted(p.name for p in first.iterdir())
    if names != sorted(p.name for p in second.iterdir()):
        return False
    # Recording is deterministic down to the bytes (h5py stores no timestamps by default).
    return all((first / name).read_bytes() == (second / name).read_bytes() for name in names)
