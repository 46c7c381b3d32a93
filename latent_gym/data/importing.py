"""``latent-gym import``: another project's dataset (LeRobotDataset, robomimic / LIBERO HDF5) as a recording.

The recording is latent_gym's own (:mod:`latent_gym.data.minari_io`), written episode by episode
through the same writer as ``latent-gym collect``, so every command that reads a collection
(train-lam, score, fit-decoder, annotate, train-policy) reads an import the same way. On disk::

    OUT/
      import.json                 {"format": "latent_gym.import", "version": 1, "source": {format,
                                   version, path, name, camera, cameras, fps, frame_shape,
                                   frame_encoding, lossy_frames}, "settings": the flags,
                                   "episodes": how many}
      episodes/unseeded_<format>_<k>/   episode k of the source (its latent_gym.json has a
                                   "source" entry: format, version, path, episode, camera, fps,
                                   lossy_frames)

Everything that can be checked (the source, the camera, the episodes asked for, the frame size,
``--out``) is checked before a frame is read. The episodes are written into a staging folder
beside ``OUT`` that is renamed to ``OUT`` once the last one is written, so a failed or stopped
import leaves no ``OUT`` at all (rerun it as it was).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from latent_gym.config_checks import check_choice, check_int, check_path, is_int
from latent_gym.data.foreign_episodes import ForeignDataset, ForeignReader

SOURCE_FORMATS = ("lerobot", "robomimic")
IMPORT_FILE = "import.json"
IMPORT_FORMAT = "latent_gym.import"
IMPORT_VERSION = 1
STAGING_SUFFIX = ".importing"


@dataclass(frozen=True)
class ImportConfig:
    """Turn a LeRobotDataset folder or a robomimic / LIBERO HDF5 file into a latent_gym recording."""

    src: str
    """The dataset: a LeRobotDataset folder (holding meta/info.json) or a robomimic / LIBERO .hdf5 file."""
    out: str
    """New recording folder to write (must not exist, or be empty)."""
    source_format: str
    """``lerobot`` (LeRobotDataset v2.0, v2.1, v3.0) or ``robomimic`` (robomimic and LIBERO HDF5)."""
    camera: str | None = None
    """Camera to import: its key (``observation.images.top``, ``agentview_image``) or short name
    (``top``, ``agentview``); default the first (robomimic: an ``agentview`` one)."""
    image_size: int | None = None
    """Resize frames to squares of this side (cv2 INTER_AREA); default keep them as stored, which
    needs square frames."""
    episodes: tuple[int, ...] = ()
    """Import only these episodes (the dataset's own indices: LeRobot ``episode_index``,
    robomimic ``demo_<k>``); default all."""
    no_actions: bool = False
    """Keep frames, rewards and instructions but no actions: an action-free recording (Stage I/II
    videos made from labelled data), as ``collect --strip-actions`` records."""
    show_progress: bool = True
    """Show a tqdm progress bar over the episodes."""

    def __post_init__(self) -> None:
        for name in ("src", "out"):
            check_path(name, getattr(self, name))
        check_choice("--from", self.source_format, SOURCE_FORMATS)
        if self.image_size is not None:
            check_int("image_size", self.image_size, minimum=8)
        if not all(is_int(index, 0) for index in self.episodes):
            raise ValueError(f"episodes must be episode indices >= 0, got {list(self.episodes)!r}")
        if len(set(self.episodes)) != len(self.episodes):
            raise ValueError(f"episodes names an episode twice: {list(self.episodes)!r}")

    def settings(self) -> dict:
        """What ``import.json`` records of the flags."""
        values = asdict(self)
        values.pop("show_progress")
        return dict(values, episodes=list(self.episodes))


@dataclass(frozen=True)
class ImportResult:
    """What one :func:`import_dataset` run wrote."""

    episodes: int
    """Episodes in the new recording."""
    frames: int
    """Frames in the new recording."""
    dataset: ForeignDataset
    """What the source holds."""
    out: str
    """The recording."""
    no_actions: bool

    def summary(self) -> str:
        """The line ``latent-gym import`` prints."""
        source = self.dataset
        codec = f"{source.frame_encoding}, lossy" if source.lossy_frames else f"{source.frame_encoding}, lossless"
        kind = "action-free" if self.no_actions or source.action_dim is None else f"{source.action_dim}-d actions"
        return (
            f"imported {self.episodes} episode(s), {self.frames} frames ({kind}) of {source.format} {source.version} "
            f"{source.path}, camera {source.camera} ({codec}), into {self.out}"
        )


def open_reader(source_format: str, src: str | os.PathLike, camera: str | None) -> ForeignReader:
    """The reader of ``src`` in ``source_format`` (``lerobot`` or ``robomimic``)."""
    if source_format == "lerobot":
        from latent_gym.data.lerobot import LeRobotReader

        if Path(src).is_file():
            raise ValueError(
                f"{src} is a file; a LeRobotDataset is a folder holding meta/info.json (for an HDF5 file use --from robomimic)"
            )
        return LeRobotReader(src, camera)
    from latent_gym.data.robomimic import RobomimicReader

    return RobomimicReader(src, camera)


def import_dataset(config: ImportConfig) -> ImportResult:
    """Write the episodes of ``config.src`` as a recording at ``config.out`` (see the module docstring)."""
    from tqdm import tqdm

    from latent_gym.atomic_files import write_json
    from latent_gym.data.minari_io import EpisodeInfo, clear_partial, write_episode

    out = Path(config.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"--out {out} already exists and is not empty; choose a new folder")
    reader = open_reader(config.source_format, config.src, config.camera)
    try:
        dataset = reader.dataset
        indices = _chosen_episodes(dataset, config.episodes)
        image_shape = _image_shape(dataset, config.image_size)
        with_actions = dataset.action_dim is not None and not config.no_actions
        info_base = dict(
            env_id=f"{dataset.format}:{dataset.name}",
            task_id=dataset.name,
            camera=dataset.camera_name,
            image_shape=image_shape,
            action_dim=dataset.action_dim or 1,
        )
        action_space = gym.spaces.Box(-np.inf, np.inf, (dataset.action_dim or 1,), np.float32)
        provenance = {
            "format": dataset.format,
            "version": dataset.version,
            "path": str(dataset.path.resolve()),
            "camera": dataset.camera,
            "fps": dataset.fps,
            "frame_encoding": dataset.frame_encoding,
            "lossy_frames": dataset.lossy_frames,
        }
        staging = out.with_name(out.name + STAGING_SUFFIX)
        shutil.rmtree(staging, ignore_errors=True)  # left by an import that was killed
        frames = 0
        try:
            staging.mkdir(parents=True)
            for index in tqdm(indices, desc="import", unit="episode", disable=not config.show_progress):
                episode = reader.read(index, config.image_size)
                terminations = np.zeros(len(episode.rewards), bool)
                terminations[-1] = True  # the episode ends here; the dataset does not say whether by success or a limit
                write_episode(
                    staging,
                    pixels=episode.pixels,
                    actions=episode.actions if with_actions else None,
                    rewards=episode.rewards,
                    terminations=terminations,
                    truncations=np.zeros(len(episode.rewards), bool),
                    is_success=episode.is_success,
                    seed=None,
                    info=EpisodeInfo(**info_base, instruction=episode.instruction),
                    action_space=action_space,
                    state=episode.state,
                    writer_token=dataset.format,
                    counter=index,
                    source=dict(provenance, episode=index),
                )
                frames += len(episode.pixels)
            clear_partial(staging)
            write_json(
                staging / IMPORT_FILE,
                {
                    "format": IMPORT_FORMAT,
                    "version": IMPORT_VERSION,
                    "source": dict(
                        provenance, name=dataset.name, cameras=list(dataset.cameras), frame_shape=list(dataset.frame_shape)
                    ),
                    "settings": config.settings(),
                    "episodes": len(indices),
                },
            )
            if out.exists():
                out.rmdir()  # checked empty above
            os.rename(staging, out)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    finally:
        reader.close()
    return ImportResult(episodes=len(indices), frames=frames, dataset=dataset, out=config.out, no_actions=not with_actions)


def _chosen_episodes(dataset: ForeignDataset, wanted: tuple[int, ...]) -> list[int]:
    available = sorted(dataset.episode_lengths)
    if not available:
        raise ValueError(f"{dataset.path} holds no episodes")
    missing = [index for index in wanted if index not in dataset.episode_lengths]
    if missing:
        raise ValueError(
            f"--episodes {' '.join(map(str, missing))}: not in {dataset.path}, which has episodes {_ranges(available)}"
        )
    chosen = list(wanted) if wanted else available
    short = [index for index in chosen if dataset.episode_lengths[index] < 2]
    if short:
        raise ValueError(
            f"episode(s) {' '.join(map(str, short))} of {dataset.path} have fewer than 2 frames (no step to record); "
            "leave them out with --episodes"
        )
    return chosen


def _image_shape(dataset: ForeignDataset, image_size: int | None) -> tuple[int, int, int]:
    height, width, channels = dataset.frame_shape
    if channels != 3:
        raise ValueError(f"camera {dataset.camera} of {dataset.path} has {channels} channels; latent_gym reads RGB frames")
    if image_size is not None:
        return (image_size, image_size, 3)
    if height != width:
        raise ValueError(
            f"camera {dataset.camera} of {dataset.path} has {width}x{height} frames; latent_gym's frames are square: "
            "pass --image-size N to resize them to NxN"
        )
    return (height, width, 3)


def _ranges(indices: list[int]) -> str:
    """``0-4, 7, 9-10`` for sorted indices."""
    parts, start = [], indices[0]
    for previous, current in zip(indices, [*indices[1:], None]):
        if current != previous + 1:
            parts.append(str(start) if start == previous else f"{start}-{previous}")
            start = current
    return ", ".join(parts)
