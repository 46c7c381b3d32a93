"""Reading and writing recorded episodes as lossless Minari datasets.

On-disk layout of a latent_gym recording (``PATH``)::

    PATH/
      collection.json              written by ``latent-gym collect`` (its settings, for --resume)
      episodes/
        seed_000000000042/         one complete Minari dataset per finished episode
          metadata.json            Minari metadata + a "latent_gym" entry (task id, camera, ...)
          main_data.hdf5           frames stored raw (jpeg_encoding=False), not JPEG
          latent_gym.json          the "latent_gym" entry again, plus steps, action space and has_actions
      .partial/                    episodes being written; renamed into episodes/ when complete

Each episode directory opens with ``minari.MinariDataset(PATH/episodes/<name>)``. Our readers
read ``latent_gym.json`` and the HDF5 file directly: Minari's metadata.json spells out every
bound of the image space (about 460 kB at 128x128), which costs more to parse than the frames.

Writing an episode into ``.partial`` and renaming it when complete makes every finished episode
durable: an interrupted run never leaves a half-written episode among the finished ones.

An action-free episode (``write_episode(actions=None)``, ``latent-gym collect --strip-actions``)
stores NaN actions, since Minari's storage needs an action array, and ``"has_actions": false`` in
its latent_gym.json (episodes written before the key existed have actions); the readers then
return no "actions" at all.

An imported episode (``latent-gym import``, :mod:`latent_gym.data.importing`) has no seed and a
``"source"`` entry: the dataset's format, layout version and path, the episode's index there,
the camera, its fps, and whether its frames passed through a lossy codec (``lossy_frames``).

Readers also accept a plain Minari dataset directory (one holding ``metadata.json``, or
``data/metadata.json`` as Minari's own cache lays it out) whose observations hold images.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from latent_gym.frames import is_image_space

EPISODES_DIR = "episodes"
PARTIAL_DIR = ".partial"
METADATA_FILE = "metadata.json"
EPISODE_FILE = "latent_gym.json"
HDF5_FILE = "main_data.hdf5"
FORMAT_VERSION = 1
_SEEDED_NAME = re.compile(r"^seed_(\d+)(?:-r(\d+))?$")


@dataclass(frozen=True)
class EpisodeInfo:
    """What a recorded episode says about where it came from."""

    env_id: str
    """Gymnasium id of the env that produced it."""
    task_id: str
    """Task name (the env id for latent_gym tasks, the task name for Meta-World MT1)."""
    camera: str
    """Camera the frames come from."""
    image_shape: tuple[int, int, int]
    """(H, W, 3) of every frame."""
    action_dim: int
    """Size of one physical action."""
    instruction: str = ""
    """The episode's language instruction (``info["instruction"]`` at reset; '' when the env has none)."""


@dataclass(frozen=True)
class EpisodeSource:
    """One episode inside a Minari dataset directory."""

    path: Path
    """Minari dataset directory holding the episode."""
    index: int
    """Episode index inside that dataset."""
    seed: int | None
    """Reset seed of the episode, where it was seeded."""
    num_steps: int
    """Number of transitions (frames minus one)."""
    # What episode_sources already read from the directory, so later readers need not read it
    # again; not part of the source's identity.
    record: dict | None = field(default=None, compare=False, repr=False)
    """The directory's latent_gym.json (None for a plain Minari dataset or when not read)."""


def episode_dir_name(seed: int | None, writer_token: str, counter: int) -> str:
    """Directory name of a new episode: seeded ones are found again by seed (for --resume)."""
    if seed is not None:
        return f"seed_{int(seed):012d}"
    return f"unseeded_{writer_token}_{counter:06d}"


def sort_key(name: str) -> tuple:
    """Canonical episode order: seeded episodes by seed, then the others by name."""
    match = _SEEDED_NAME.match(name)
    if match:
        return (0, int(match.group(1)), int(match.group(2) or 0), name)
    return (1, 0, 0, name)


def seed_of(name: str) -> int | None:
    match = _SEEDED_NAME.match(name)
    return int(match.group(1)) if match else None


def write_episode(
    root: str | os.PathLike,
    *,
    pixels: np.ndarray,
    actions: np.ndarray | None,
    rewards: np.ndarray,
    terminations: np.ndarray,
    truncations: np.ndarray,
    is_success: np.ndarray,
    seed: int | None,
    info: EpisodeInfo,
    action_space: gym.spaces.Space,
    state: np.ndarray | None = None,
    env_spec: Any = None,
    writer_token: str = "",
    counter: int = 0,
    source: dict | None = None,
) -> Path:
    """Write one finished episode as its own Minari dataset under ``root/episodes``.

    ``pixels`` is (T+1, H, W, 3) uint8, ``actions`` (T, d_a), the per-step arrays (T,) except
    ``is_success`` (T+1,: the reset info first). ``actions=None`` writes an action-free episode:
    NaN actions of ``info.action_dim`` values (Minari needs some) and ``"has_actions": false``.
    Returns the episode directory.
    """
    from minari import __version__ as minari_version
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage
    from minari.serialization import serialize_space

    # Absolute: Minari's size bookkeeping breaks on relative paths.
    root = Path(root).resolve()
    has_actions = actions is not None
    num_steps = len(actions) if has_actions else len(rewards)
    if not has_actions:  # NaN, so that any use of these placeholders is loud
        actions = np.full((num_steps, info.action_dim), np.nan, dtype=np.float32)
    if pixels.shape[0] != num_steps + 1:
        raise ValueError(f"an episode of {num_steps} steps needs {num_steps + 1} frames, got {pixels.shape[0]}")
    if num_steps == 0:
        raise ValueError("an episode needs at least one step to be recorded")
    episodes_dir = root / EPISODES_DIR
    partial_dir = root / PARTIAL_DIR
    episodes_dir.mkdir(parents=True, exist_ok=True)
    partial_dir.mkdir(parents=True, exist_ok=True)

    observations: dict[str, np.ndarray] = {"pixels": np.ascontiguousarray(pixels, dtype=np.uint8)}
    obs_spaces: dict[str, gym.Space] = {"pixels": gym.spaces.Box(0, 255, pixels.shape[1:], np.uint8)}
    if state is not None:
        observations["state"] = np.asarray(state, dtype=np.float64)
        obs_spaces["state"] = gym.spaces.Box(-np.inf, np.inf, state.shape[1:], np.float64)

    staging = partial_dir / f"{uuid.uuid4().hex}"
    storage = MinariStorage.new(
        staging,
        observation_space=gym.spaces.Dict(obs_spaces),
        action_space=action_space,
        env_spec=_serializable_spec(env_spec),
        data_format="hdf5",
        jpeg_encoding=False,
    )
    buffer = EpisodeBuffer(
        id=None,
        seed=seed,
        observations=observations,
        actions=np.asarray(actions, dtype=np.float32),
        rewards=np.asarray(rewards, dtype=np.float64),
        terminations=np.asarray(terminations, dtype=bool),
        truncations=np.asarray(truncations, dtype=bool),
        infos={"is_success": np.asarray(is_success, dtype=bool)},
    )
    storage.update_episodes([buffer])
    safe_name = re.sub(r"[^-_\w]", "_", re.sub(r"-v\d+$", "", info.task_id)) or "episode"
    own = {
        "format_version": FORMAT_VERSION,
        "env_id": info.env_id,
        "task_id": info.task_id,
        "camera": info.camera,
        "image_shape": list(info.image_shape),
        "action_dim": info.action_dim,
        "seed": seed,
        "instruction": info.instruction,
    }
    if source is not None:
        own["source"] = source
    storage.update_metadata({"dataset_id": f"latent_gym/{safe_name}-v0", "minari_version": minari_version, "latent_gym": own})
    sidecar = dict(
        own,
        num_steps=num_steps,
        action_space=serialize_space(action_space),
        has_state=state is not None,
        has_actions=has_actions,
    )
    (staging / EPISODE_FILE).write_text(json.dumps(sidecar, indent=1))
    name = episode_dir_name(seed, writer_token, counter)
    target = episodes_dir / name
    repeat = 0
    while True:
        try:
            # rename is atomic: the episode appears complete or not at all.
            os.rename(staging, target)
            return target
        except OSError:
            if not target.exists():
                raise
            repeat += 1
            target = episodes_dir / f"{name}-r{repeat}"


def _serializable_spec(env_spec):
    if env_spec is None:
        return None
    try:
        env_spec.to_json()
    except Exception:  # noqa: BLE001 - specs with lambdas or objects cannot be stored
        return None
    return env_spec


def clear_partial(root: str | os.PathLike) -> None:
    """Remove episodes an interrupted run left half-written."""
    shutil.rmtree(Path(root) / PARTIAL_DIR, ignore_errors=True)


def recorded_episode_dirs(root: str | os.PathLike) -> list[Path]:
    """Finished episode directories of a latent_gym recording, in canonical order."""
    episodes_dir = Path(root) / EPISODES_DIR
    if not episodes_dir.is_dir():
        return []
    names = [p.name for p in episodes_dir.iterdir() if (p / EPISODE_FILE).is_file()]
    return [episodes_dir / name for name in sorted(names, key=sort_key)]


def recorded_seeds(root: str | os.PathLike) -> set[int]:
    """Seeds of the finished episodes in a recording."""
    return {seed for seed in (seed_of(p.name) for p in recorded_episode_dirs(root)) if seed is not None}


def _read_json(path: Path) -> dict:
    try:
        with open(path) as file:
            return json.load(file)
    except json.JSONDecodeError as error:
        raise ValueError(f"corrupt metadata file {path}: {error}") from error


def read_metadata(dataset_dir: Path) -> dict:
    """Minari's metadata.json of a dataset directory."""
    return _read_json(Path(dataset_dir) / METADATA_FILE)


def read_episode_record(episode_dir: Path) -> dict | None:
    """The latent_gym.json of one of our episode directories (None for other Minari datasets)."""
    path = Path(episode_dir) / EPISODE_FILE
    return _read_json(path) if path.is_file() else None


def minari_dirs(path: str | os.PathLike) -> list[Path]:
    """The Minari dataset directories behind ``path`` (a recording or a plain Minari dataset)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no dataset at {path}: the path does not exist")
    if (path / METADATA_FILE).is_file():
        return [path]
    if (path / "data" / METADATA_FILE).is_file():
        return [path / "data"]
    dirs = recorded_episode_dirs(path)
    if not dirs:
        raise FileNotFoundError(
            f"no dataset at {path}: expected a latent_gym recording (an '{EPISODES_DIR}/' folder of "
            f"finished episodes) or a Minari dataset folder holding {METADATA_FILE}"
        )
    return dirs


def episode_sources(path: str | os.PathLike) -> list[EpisodeSource]:
    """Every episode behind ``path`` in canonical order, without reading frames."""
    sources = []
    for dataset_dir in minari_dirs(path):
        record = read_episode_record(dataset_dir)
        if record is not None:
            sources.append(EpisodeSource(dataset_dir, 0, record.get("seed"), int(record["num_steps"]), record=record))
            continue
        storage = _open_storage(dataset_dir)
        for index, episode_meta in enumerate(storage.get_episode_metadata(range(storage.total_episodes))):
            sources.append(EpisodeSource(dataset_dir, index, episode_meta.get("seed"), int(episode_meta["total_steps"])))
    return sources


def _open_storage(dataset_dir: Path):
    from minari.dataset.minari_storage import MinariStorage

    try:
        return MinariStorage.read(dataset_dir)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"cannot open the Minari dataset at {dataset_dir}: {error}") from error


def episode_info(dataset_dir: Path, source: EpisodeSource | None = None) -> EpisodeInfo:
    """Provenance of the episodes in one Minari dataset directory, checked for pixels.

    ``source``, one of :func:`episode_sources`' sources in ``dataset_dir``, lends the
    latent_gym.json it already read, so the file is not read again.
    """
    record = source.record if source is not None and source.record is not None else read_episode_record(dataset_dir)
    if record is not None:
        return EpisodeInfo(
            env_id=record["env_id"],
            task_id=record["task_id"],
            camera=record["camera"],
            image_shape=tuple(record["image_shape"]),
            action_dim=int(record["action_dim"]),
            instruction=record.get("instruction", ""),
        )
    metadata = read_metadata(dataset_dir)
    storage = _open_storage(dataset_dir)
    key, space = _pixel_space(storage.observation_space, dataset_dir)
    action_shape = storage.action_space.shape or (1,)
    spec = metadata.get("env_spec")
    env_id = json.loads(spec)["id"] if isinstance(spec, str) else metadata.get("dataset_id", "")
    return EpisodeInfo(env_id, metadata.get("dataset_id", env_id), key, tuple(space.shape), int(np.prod(action_shape)))


def _pixel_space(space: gym.Space, where: Path) -> tuple[str, gym.spaces.Box]:
    if is_image_space(space):
        return "pixels", space
    if isinstance(space, gym.spaces.Dict) and "pixels" in space.spaces:
        pixels = space.spaces["pixels"]
        if is_image_space(pixels):
            return "pixels", pixels
        if isinstance(pixels, gym.spaces.Dict):
            for name, sub in pixels.spaces.items():
                if is_image_space(sub):
                    return name, sub
    raise ValueError(
        f"the dataset at {where} has no pixel observations (HxWx3 uint8 under 'pixels'); its observation space is {space}"
    )


def record_has_actions(record: dict | None) -> bool:
    """Whether an episode with this latent_gym.json (None: a plain Minari dataset) carries actions."""
    return record is None or bool(record.get("has_actions", True))


def read_episodes(sources: list[EpisodeSource]) -> Iterator[tuple[EpisodeSource, dict]]:
    """Yield each source with its episode as arrays: pixels, actions, rewards, ... (no "actions"
    for an action-free episode)."""
    by_dir: dict[Path, list[EpisodeSource]] = {}
    for source in sources:
        by_dir.setdefault(source.path, []).append(source)
    for dataset_dir, wanted in by_dir.items():
        if (dataset_dir / EPISODE_FILE).is_file():
            record = wanted[0].record if wanted[0].record is not None else read_episode_record(dataset_dir)
            yield wanted[0], _read_own_episode(dataset_dir, record_has_actions(record))
            continue
        storage = _open_storage(dataset_dir)
        if storage.jpeg_encoding:
            raise ValueError(
                f"the dataset at {dataset_dir} stores JPEG-encoded frames (lossy); record with "
                "jpeg_encoding=False (RecordFramePairs does) so pixel differences stay exact"
            )
        for source, raw in zip(wanted, storage.get_episodes([s.index for s in wanted])):
            yield source, _episode_arrays(raw, dataset_dir)


def _read_own_episode(episode_dir: Path, has_actions: bool = True) -> dict:
    """One of our episodes straight from its HDF5 file (layout written by Minari's HDF5 storage)."""
    import h5py

    path = episode_dir / HDF5_FILE
    try:
        with h5py.File(path, "r") as file:
            group = file["episode_0"]
            observations = group["observations"]
            raw = {
                "observations": {key: observations[key][()] for key in observations},
                "actions": group["actions"][()] if has_actions else None,  # action-free: NaN placeholders
                "rewards": group["rewards"][()],
                "terminations": group["terminations"][()],
                "truncations": group["truncations"][()],
                "infos": {key: group["infos"][key][()] for key in group["infos"]} if "infos" in group else None,
            }
    except (OSError, KeyError) as error:
        raise ValueError(f"cannot read the episode file {path}: {error}") from error
    return _episode_arrays(raw, episode_dir, has_actions)


def _episode_arrays(raw: dict, where: Path, has_actions: bool = True) -> dict:
    observations = raw["observations"]
    state = None
    if isinstance(observations, dict):
        state = observations.get("state")
        pixels = observations.get("pixels")
        if isinstance(pixels, dict):
            pixels = next(iter(pixels.values()))
    else:
        pixels = observations
    if not isinstance(pixels, np.ndarray) or pixels.dtype != np.uint8 or pixels.ndim != 4 or pixels.shape[-1] != 3:
        raise ValueError(f"the dataset at {where} has no pixel observations (HxWx3 uint8 frames)")
    rewards = np.asarray(raw["rewards"], dtype=np.float64)
    num_steps = len(rewards)
    infos = raw.get("infos") or {}
    success = np.asarray(infos.get("is_success", np.zeros(num_steps + 1, bool)), dtype=bool)
    arrays: dict = {"pixels": pixels}
    if has_actions:
        actions = np.asarray(raw["actions"], dtype=np.float32)
        arrays["actions"] = actions.reshape(len(actions), -1)
    arrays.update(
        rewards=rewards,
        terminations=np.asarray(raw["terminations"], dtype=bool),
        truncations=np.asarray(raw["truncations"], dtype=bool),
        # Stored with the reset info first; callers get one flag per step, like rewards.
        is_success=success[1:] if len(success) == num_steps + 1 else success,
    )
    if state is not None:
        arrays["state"] = np.asarray(state)
    return arrays
