"""``latent-gym export --to lerobot``: a recording or an annotated set as a LeRobotDataset v3.0 folder.

The folder is the layout :mod:`latent_gym.data.lerobot` describes (and reads back), written with
pyarrow and imageio-ffmpeg alone, so LeRobot's own ``LeRobotDataset(repo_id, root=OUT)`` loads it
(checked with lerobot 0.4.4; see docs/interop.md). Each episode of T steps is T + 1 rows: row t
holds frame o_t, and for t < T the action a_t (and the latent z_t of an annotated set) with
``next.reward``, ``next.done`` and ``next.success`` of step t. The last row, whose action has no
outcome in the recording, repeats the last action (and latent) with reward 0, done and the last
success flag; importing the export drops that row's action again, so export -> import gives the
recording back.

Features: ``observation.images.<camera>`` (PNG bytes in the parquet, lossless, or an AV1 / H.264
MP4, lossy), ``observation.state`` (float32, where the recording has one), ``action`` (float32,
labelled recordings), ``latent_action`` (float32, annotated sets), ``next.reward`` (float32),
``next.done`` and ``next.success`` (bool; recordings), then LeRobot's ``timestamp``,
``frame_index``, ``episode_index``, ``index`` and ``task_index``; the tasks are the episodes'
instructions. ``meta/info.json`` also has a ``latent_gym`` entry saying what was exported.
Everything is written into a staging folder renamed to ``OUT`` at the end.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from latent_gym.config_checks import check_choice, check_int, check_path
from latent_gym.data.lerobot import ACTION_KEY, CAMERA_PREFIX, DONE_KEY, REWARD_KEY, STATE_KEY, SUCCESS_KEY

EXPORT_FORMATS = ("lerobot",)
FRAME_ENCODINGS = ("png", "av1", "h264")
CODEBASE_VERSION = "v3.0"
LATENT_KEY = "latent_action"
CHUNKS_SIZE = 1000
"""Files per chunk folder, and the size at which a data (parquet) or video (MP4) file is closed
and the next begun, as LeRobot's defaults."""
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
STATS_FRAMES = 100
STATS_SIDE = 150
STAGING_SUFFIX = ".exporting"


@dataclass(frozen=True)
class ExportConfig:
    """Write a recording (``collect``, ``import``) or an annotated set (``annotate``) as a LeRobotDataset v3.0 folder."""

    data: str
    """The recording folder, or an annotation folder (its latents become the ``latent_action`` feature)."""
    out: str
    """New dataset folder to write (must not exist, or be empty); load it with ``LeRobotDataset(repo_id, root=OUT)``."""
    to: str = "lerobot"
    """The format to write: ``lerobot`` (LeRobotDataset v3.0)."""
    frames: str = "png"
    """How frames are stored: ``png`` (image feature, PNG bytes in the parquet: lossless), ``av1``
    (LeRobot's default video codec) or ``h264`` (MP4 video features, yuv420p: lossy)."""
    crf: int = 30
    """Constant rate factor of the av1 / h264 encoder (lower keeps more detail; 30 is LeRobot's)."""
    fps: int | None = None
    """Frames per second in info.json and the videos; default the recording's (an import's
    source fps, or the env's ``metadata["render_fps"]``)."""
    robot_type: str | None = None
    """``robot_type`` in info.json (LeRobot's field; free text)."""
    show_progress: bool = True
    """Show a tqdm progress bar over the episodes."""

    def __post_init__(self) -> None:
        for name in ("data", "out"):
            check_path(name, getattr(self, name))
        check_choice("to", self.to, EXPORT_FORMATS)
        check_choice("frames", self.frames, FRAME_ENCODINGS)
        check_int("crf", self.crf, minimum=0)
        if self.fps is not None:
            check_int("fps", self.fps)


@dataclass(frozen=True)
class ExportResult:
    """What one :func:`export_lerobot` run wrote."""

    episodes: int
    frames: int
    out: str
    kind: str
    """``recording`` or ``annotation``."""
    features: tuple[str, ...]
    """The dataset's feature keys."""
    frame_encoding: str
    fps: int

    def summary(self) -> str:
        """The line ``latent-gym export`` prints."""
        lossy = "lossless" if self.frame_encoding == "png" else "lossy"
        return (
            f"exported {self.episodes} episode(s), {self.frames} frames of the {self.kind} as LeRobotDataset "
            f"{CODEBASE_VERSION} ({self.frame_encoding} frames, {lossy}; {self.fps} fps) into {self.out}; "
            f"features: {', '.join(self.features)}"
        )


@dataclass(frozen=True)
class _Episode:
    pixels: np.ndarray
    actions: np.ndarray | None
    latents: np.ndarray | None
    state: np.ndarray | None
    steps: dict | None
    """``rewards``, ``done`` and ``is_success`` (T,) after each step; None for an annotated set."""
    instruction: str


@dataclass(frozen=True)
class _Input:
    kind: str
    camera: str
    image_shape: tuple[int, int, int]
    fps: int
    episodes: Iterator[_Episode]
    count: int
    provenance: dict


def export_lerobot(config: ExportConfig) -> ExportResult:
    """Write ``config.data`` as a LeRobotDataset v3.0 folder at ``config.out`` (see the module docstring)."""
    from tqdm import tqdm

    out = Path(config.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"--out {out} already exists and is not empty; choose a new folder")
    source = _open_input(Path(config.data), config.fps)
    staging = out.with_name(out.name + STAGING_SUFFIX)
    shutil.rmtree(staging, ignore_errors=True)  # left by an export that was killed
    writer = _DatasetWriter(staging, source, config)
    try:
        for episode in tqdm(source.episodes, total=source.count, desc="export", unit="episode", disable=not config.show_progress):
            writer.add(episode)
        writer.finish(config.robot_type)
        if out.exists():
            out.rmdir()  # checked empty above
        os.rename(staging, out)
    except BaseException:
        writer.abort()
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return ExportResult(
        episodes=writer.episode_count,
        frames=writer.frame_count,
        out=config.out,
        kind=source.kind,
        features=tuple(writer.features),
        frame_encoding=config.frames,
        fps=source.fps,
    )


# ---------------------------------------------------------------------------------- reading
def _open_input(path: Path, fps: int | None) -> _Input:
    """The episodes of a recording or an annotation folder, with what the dataset's metadata needs."""
    from latent_gym.data.action_labels import sources_have_actions
    from latent_gym.data.annotation import ANNOTATION_FILE, load_annotated_episodes, read_annotation
    from latent_gym.data.minari_io import episode_info, episode_sources, read_episodes

    if not path.exists():
        raise FileNotFoundError(f"no recording or annotation at {path}: the path does not exist")
    if (path / ANNOTATION_FILE).is_file():
        document = read_annotation(path)
        recording = Path(document["source"])
        if not recording.exists():
            raise FileNotFoundError(f"the recording {recording} that {path / ANNOTATION_FILE} annotates does not exist")
        sources = episode_sources(recording)
        kind, provenance = "annotation", {"annotation": str(path.resolve()), "recording": str(recording), "lam": document["lam"]}

        def episodes() -> Iterator[_Episode]:
            for item in load_annotated_episodes(path):
                yield _Episode(item.pixels, None, item.latents, item.state, None, item.instruction)

    else:
        sources = episode_sources(path)
        labelled = sources_have_actions(sources, path)
        kind, provenance = "recording", {"recording": str(path.resolve())}

        def episodes() -> Iterator[_Episode]:
            for source, arrays in read_episodes(sources):
                steps = {
                    "rewards": arrays["rewards"],
                    "done": arrays["terminations"] | arrays["truncations"],
                    "is_success": arrays["is_success"],
                }
                actions = arrays["actions"] if labelled else None
                yield _Episode(
                    arrays["pixels"], actions, None, arrays.get("state"), steps, str((source.record or {}).get("instruction", ""))
                )

    first = sources[0]
    info = episode_info(first.path, first)
    record = first.record or {}
    imported = record.get("source") or {}
    if imported:
        provenance["imported_from"] = {key: imported.get(key) for key in ("format", "version", "path", "lossy_frames")}
    return _Input(
        kind=kind,
        camera=info.camera,
        image_shape=tuple(info.image_shape),
        fps=_frames_per_second(fps, imported.get("fps"), info.env_id, path),
        episodes=episodes(),
        count=len(sources),
        provenance=provenance,
    )


def _frames_per_second(requested: int | None, imported: float | None, env_id: str, where: Path) -> int:
    """``requested``, else an import's source fps, else the env's ``metadata["render_fps"]``."""
    found = requested if requested is not None else imported if imported else _env_fps(env_id)
    if found is None:
        raise ValueError(f"{where} does not say its frame rate (env {env_id!r} is not registered here): pass --fps N")
    if abs(found - round(found)) > 1e-6:
        raise ValueError(f"LeRobot needs a whole number of frames per second; {where} has {found:g}: pass --fps N")
    return int(round(found))


def _env_fps(env_id: str) -> float | None:
    """``metadata["render_fps"]`` of the env class behind ``env_id``, without making the env."""
    import gymnasium as gym

    try:
        spec = gym.spec(env_id)
        creator = (
            gym.envs.registration.load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
        )
    except (gym.error.Error, ImportError, AttributeError, ValueError):
        return None
    fps = (getattr(creator, "metadata", None) or {}).get("render_fps")
    return float(fps) if fps else None


# ---------------------------------------------------------------------------------- writing
class _DatasetWriter:
    """Appends episodes to the data and video files of a LeRobotDataset folder, then writes its metadata."""

    def __init__(self, root: Path, source: _Input, config: ExportConfig):
        self.root, self.source, self.config = root, source, config
        self.fps = source.fps
        self.camera_key = CAMERA_PREFIX + source.camera
        self.features: dict[str, dict] = {}
        self.tasks: dict[str, int] = {}
        self.episode_rows: list[dict] = []
        self.episode_stats: list[dict] = []
        self.episode_count = self.frame_count = 0
        self._data = _RollingFile(DATA_FILE_MB)
        self._video = _RollingFile(VIDEO_FILE_MB)
        self._parquet = None
        self._schema = None
        self._video_writer = None
        self._video_frames = 0  # frames already in the current video file
        self._dtypes: dict[str, str] = {}  # numpy dtype names of the scalar features

    # one episode -------------------------------------------------------------------------
    def add(self, episode: _Episode) -> None:
        import pyarrow as pa

        pixels = episode.pixels
        if tuple(pixels.shape[1:]) != self.source.image_shape:
            raise ValueError(
                f"episode {self.episode_count} has frames of {pixels.shape[1:]}, but the first episode's are {self.source.image_shape}"
            )
        length = len(pixels)
        columns, stats = {}, {}
        if self.config.frames == "png":
            columns[self.camera_key] = pa.array([{"bytes": _png(frame), "path": None} for frame in pixels], type=_image_type())
        stats[self.camera_key] = _image_stats(pixels)
        vectors = {
            STATE_KEY: episode.state,
            ACTION_KEY: _with_last_repeated(episode.actions),
            LATENT_KEY: _with_last_repeated(episode.latents),
        }
        for key, values in vectors.items():
            if values is not None:
                values = np.asarray(values, np.float32).reshape(length, -1)
                columns[key] = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])
                stats[key] = _vector_stats(values)
        if episode.steps is not None:
            steps = episode.steps
            scalars = {
                REWARD_KEY: np.append(steps["rewards"], 0.0).astype(np.float32),
                DONE_KEY: np.append(steps["done"], True),
                SUCCESS_KEY: np.append(steps["is_success"], steps["is_success"][-1]),
            }
            for key, values in scalars.items():
                columns[key] = pa.array(values)
                self._dtypes[key] = values.dtype.name
                stats[key] = _vector_stats(values.reshape(length, 1).astype(np.float64))
        task = self.tasks.setdefault(episode.instruction, len(self.tasks))
        start = self.frame_count
        indices = {
            "timestamp": (np.arange(length) / self.fps).astype(np.float32),
            "frame_index": np.arange(length, dtype=np.int64),
            "episode_index": np.full(length, self.episode_count, np.int64),
            "index": np.arange(start, start + length, dtype=np.int64),
            "task_index": np.full(length, task, np.int64),
        }
        for key, values in indices.items():
            columns[key] = pa.array(values)
            self._dtypes[key] = values.dtype.name
            stats[key] = _vector_stats(values.reshape(length, 1).astype(np.float64))
        if not self.features:
            self.features = self._feature_table(columns, pixels.shape[1:])
        row = {"episode_index": self.episode_count, "tasks": [episode.instruction], "length": length}
        row.update(self._write_rows(pa.table(columns)))
        if self.config.frames != "png":
            row.update(self._write_video(pixels))
        self.episode_rows.append(row)
        self.episode_stats.append(stats)
        self.episode_count += 1
        self.frame_count += length

    def _feature_table(self, columns: dict, frame_shape: tuple[int, ...]) -> dict[str, dict]:
        camera = {
            "dtype": "image" if self.config.frames == "png" else "video",
            "shape": list(frame_shape),
            "names": ["height", "width", "channels"],
        }
        features = {self.camera_key: camera}
        names = {STATE_KEY: "state", ACTION_KEY: "action", LATENT_KEY: "latent"}
        for key, column in columns.items():
            if key == self.camera_key:
                continue
            if key in names:
                size = column.type.list_size
                features[key] = {"dtype": "float32", "shape": [size], "names": [f"{names[key]}_{i}" for i in range(size)]}
            else:
                features[key] = {"dtype": self._dtypes[key], "shape": [1], "names": None}
        return features

    def _write_rows(self, table) -> dict:
        import pyarrow.parquet as pq

        if self._schema is None:
            self._schema = table.schema
        if set(table.schema.names) != set(self._schema.names):
            raise ValueError(
                f"episode {self.episode_count} has the features {sorted(table.schema.names)}, "
                f"but the first episode has {sorted(self._schema.names)}"
            )
        table = table.select(self._schema.names)  # one column order for every episode
        if self._parquet is not None and self._data.full(table.nbytes):
            self._parquet.close()
            self._parquet = None
            self._data.next()
        if self._parquet is None:
            path = self.root / DATA_PATH.format(**self._data.indices())
            path.parent.mkdir(parents=True, exist_ok=True)
            self._parquet = pq.ParquetWriter(path, self._schema, compression="snappy")
        self._parquet.write_table(table)
        self._data.grow(table.nbytes)
        start = self.frame_count
        return {
            "data/chunk_index": self._data.chunk,
            "data/file_index": self._data.file,
            "dataset_from_index": start,
            "dataset_to_index": start + table.num_rows,
        }

    def _write_video(self, pixels: np.ndarray) -> dict:
        from latent_gym.data.video_files import VideoFileWriter

        if self._video_writer is not None:
            path = self._video_writer.path  # what ffmpeg has written so far (it may still hold every packet)
            self._video.size = path.stat().st_size if path.exists() else 0
        if self._video_writer is not None and self._video.full(0):
            self._video_writer.close()
            self._video_writer = None
            self._video.next()
        if self._video_writer is None:
            path = self.root / VIDEO_PATH.format(video_key=self.camera_key, **self._video.indices())
            self._video_writer = VideoFileWriter(path, self.fps, codec=self.config.frames, crf=self.config.crf)
            self._video_frames = 0
        first = self._video_frames
        for frame in pixels:
            self._video_writer.add(frame)
        self._video_frames += len(pixels)
        prefix = f"videos/{self.camera_key}/"
        return {
            prefix + "chunk_index": self._video.chunk,
            prefix + "file_index": self._video.file,
            prefix + "from_timestamp": first / self.fps,
            prefix + "to_timestamp": self._video_frames / self.fps,
        }

    # the metadata ------------------------------------------------------------------------
    def finish(self, robot_type: str | None) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        from latent_gym.atomic_files import write_json

        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None
        if self._video_writer is not None:
            self._video_writer.close()
            self._video_writer = None
        if self.episode_count == 0:
            raise ValueError(f"{self.config.data} holds no episodes to export")
        if self.config.frames != "png":
            self.features[self.camera_key]["info"] = self._video_info()
        rows = []
        for row, stats in zip(self.episode_rows, self.episode_stats):
            flat = {f"stats/{key}/{name}": value for key, table in stats.items() for name, value in _jsonable(table).items()}
            rows.append({**row, **flat, "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        path = self.root / EPISODES_PATH
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pylist(rows), path)
        self._write_tasks()
        write_json(
            self.root / "meta" / "stats.json",
            {key: _jsonable(value) for key, value in _aggregate(self.episode_stats).items()},
            indent=4,
        )
        info = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": robot_type,
            "total_episodes": self.episode_count,
            "total_frames": self.frame_count,
            "total_tasks": len(self.tasks),
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": DATA_FILE_MB,
            "video_files_size_in_mb": VIDEO_FILE_MB,
            "fps": self.fps,
            "splits": {"train": f"0:{self.episode_count}"},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self.config.frames != "png" else None,
            "features": self.features,
            "latent_gym": dict(
                self.source.provenance, kind=self.source.kind, frames=self.config.frames, lossy_frames=self.config.frames != "png"
            ),
        }
        write_json(self.root / "meta" / "info.json", info, indent=4)

    def _video_info(self) -> dict:
        from latent_gym.data.video_files import video_stream

        stream = video_stream(self.root / VIDEO_PATH.format(video_key=self.camera_key, chunk_index=0, file_index=0))
        return {
            "video.height": stream.height,
            "video.width": stream.width,
            "video.codec": stream.codec,
            "video.pix_fmt": stream.pixel_format,
            "video.is_depth_map": False,
            "video.fps": self.fps,
            "video.channels": 3,
            "has_audio": False,
        }

    def _write_tasks(self) -> None:
        """meta/tasks.parquet as LeRobot reads it (pandas.read_parquet): task_index, indexed by the task text."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        index = "__index_level_0__"
        pandas = {
            "index_columns": [index],
            "column_indexes": [
                {
                    "name": None,
                    "field_name": None,
                    "pandas_type": "unicode",
                    "numpy_type": "object",
                    "metadata": {"encoding": "UTF-8"},
                }
            ],
            "columns": [
                {
                    "name": "task_index",
                    "field_name": "task_index",
                    "pandas_type": "int64",
                    "numpy_type": "int64",
                    "metadata": None,
                },
                {"name": None, "field_name": index, "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
            ],
            "creator": {"library": "latent_gym", "version": "1"},
            "pandas_version": "2.2.0",
        }
        table = pa.table(
            {"task_index": pa.array(list(self.tasks.values()), pa.int64()), index: pa.array(list(self.tasks), pa.string())}
        )
        pq.write_table(
            table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()}), self.root / "meta" / "tasks.parquet"
        )

    def abort(self) -> None:
        """Close the open files after a failure (the caller removes the staging folder)."""
        for name in ("_parquet", "_video_writer"):
            handle = getattr(self, name)
            setattr(self, name, None)
            if handle is not None:
                try:
                    handle.close()
                except Exception:  # noqa: BLE001 - a half-written file is removed with the staging folder
                    pass


class _RollingFile:
    """Chunk and file indices of a run of files each closed once it reaches ``limit_mb``."""

    def __init__(self, limit_mb: int):
        self.limit = limit_mb * 1024 * 1024
        self.chunk = self.file = 0
        self.size = 0

    def full(self, adding: int) -> bool:
        return self.size > 0 and self.size + adding >= self.limit

    def grow(self, size: int) -> None:
        self.size += size

    def next(self) -> None:
        self.chunk, self.file = (self.chunk + 1, 0) if self.file == CHUNKS_SIZE - 1 else (self.chunk, self.file + 1)
        self.size = 0

    def indices(self) -> dict[str, int]:
        return {"chunk_index": self.chunk, "file_index": self.file}


def _image_type():
    """The arrow type of a Hugging Face ``datasets.Image`` cell, which LeRobot's image features are."""
    import pyarrow as pa

    return pa.struct([("bytes", pa.binary()), ("path", pa.string())])


def _png(frame: np.ndarray) -> bytes:
    import cv2

    ok, encoded = cv2.imencode(".png", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("a frame could not be encoded as PNG")
    return encoded.tobytes()


def _with_last_repeated(values: np.ndarray | None) -> np.ndarray | None:
    return None if values is None else np.concatenate([values, values[-1:]])


def _vector_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """min, max, mean, std, count and quantiles of (N, d) values over N, each (d,) (count (1,))."""
    stats = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)]),
    }
    for q, value in zip(QUANTILES, np.quantile(values, QUANTILES, axis=0)):
        stats[f"q{round(q * 100):02d}"] = value
    return stats


def _image_stats(pixels: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel stats of (N, H, W, 3) frames on LeRobot's [0, 1] scale, each (3, 1, 1) (count (1,)).

    Like LeRobot's, they come from a sample: at most ``STATS_FRAMES`` frames, evenly spaced, and
    every k-th pixel of those, so that a side has at most ``STATS_SIDE`` of them.
    """
    frames = pixels[np.unique(np.linspace(0, len(pixels) - 1, STATS_FRAMES).round().astype(int))]
    stride = max(1, -(-max(pixels.shape[1:3]) // STATS_SIDE))
    channels = frames[:, ::stride, ::stride].reshape(-1, 3).astype(np.float64) / 255.0
    stats = {key: value.reshape(3, 1, 1) for key, value in _vector_stats(channels).items() if key != "count"}
    stats["count"] = np.array([len(pixels)])  # frames, as LeRobot counts them
    return stats


def _aggregate(per_episode: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """Dataset stats from episode stats: exact min, max, mean and std; count-weighted quantiles (as LeRobot)."""
    combined = {}
    for key in per_episode[0]:
        tables = [stats[key] for stats in per_episode]
        counts = np.array([table["count"][0] for table in tables], np.float64)
        weights = counts / counts.sum()

        def weighted(name, tables=tables, weights=weights):
            return sum(w * table[name] for w, table in zip(weights, tables))

        mean = weighted("mean")
        variance = sum(w * (table["std"] ** 2 + (table["mean"] - mean) ** 2) for w, table in zip(weights, tables))
        result = {
            "min": np.min([table["min"] for table in tables], axis=0),
            "max": np.max([table["max"] for table in tables], axis=0),
            "mean": mean,
            "std": np.sqrt(variance),
            "count": np.array([int(counts.sum())]),
        }
        for q in QUANTILES:
            name = f"q{round(q * 100):02d}"
            result[name] = weighted(name)
        combined[key] = result
    return combined


def _jsonable(stats: dict[str, np.ndarray]) -> dict[str, list]:
    return {name: np.asarray(value).tolist() for name, value in stats.items()}
