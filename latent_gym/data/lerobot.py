"""LeRobotDataset folders (codebase versions v2.0, v2.1 and v3.0): their layout, and reading their episodes.

What a LeRobotDataset folder holds (learned from LeRobot 0.3.3, which writes v2.1, and 0.4.4, which
writes v3.0)::

    meta/info.json       codebase_version, fps, features {key: {dtype, shape, names[, info]}},
                         data_path and video_path (format strings), chunks_size, totals
    v3.0: meta/tasks.parquet                    task_index, with the task text as the pandas index
          meta/episodes/chunk-000/file-000.parquet   episode_index, tasks, length, data/chunk_index,
                                                data/file_index, dataset_from_index, dataset_to_index,
                                                videos/<key>/{chunk_index,file_index,from_timestamp,to_timestamp},
                                                stats/<feature>/<stat>
          data/chunk-000/file-000.parquet       the frames of many episodes, one row each
          videos/<key>/chunk-000/file-000.mp4   the camera stream of many episodes, back to back
    v2.x: meta/tasks.jsonl, meta/episodes.jsonl  one JSON object a line
          data/chunk-000/episode_000000.parquet  one file per episode
          videos/chunk-000/<key>/episode_000000.mp4

A row is one frame: its features (``observation.images.<camera>``, ``observation.state``,
``action``, ``next.reward``, ...) and ``timestamp``, ``frame_index``, ``episode_index``, ``index``,
``task_index``. A camera of dtype ``video`` lives in the MP4 (frame at ``from_timestamp + timestamp``),
one of dtype ``image`` in the parquet as ``{"bytes": PNG or JPEG, "path": ...}``.

An episode of N rows becomes N frames and N - 1 steps: the action of row t takes frame t to
frame t + 1, so the last row's action, whose outcome has no frame, is dropped with its
``next.reward``; its ``next.success`` counts for the last frame (``latent-gym export`` writes the
last action again in that row, reward 0, and the last success).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from latent_gym.data.foreign_episodes import ForeignDataset, ForeignEpisode, resolve_camera
from latent_gym.frames import resize_frames

INFO_PATH = Path("meta/info.json")
CAMERA_PREFIX = "observation.images."
STATE_KEY = "observation.state"
ACTION_KEY = "action"
REWARD_KEY = "next.reward"
SUCCESS_KEY = "next.success"
DONE_KEY = "next.done"
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""The features LeRobot adds to every dataset, in its order."""
SUPPORTED_VERSIONS = ("v2.0", "v2.1", "v3.0")
LOSSLESS_VIDEO_CODECS = ("ffv1", "png", "rawvideo", "huffyuv", "utvideo")


def read_info(root: str | os.PathLike) -> dict:
    """The checked ``meta/info.json`` of the LeRobotDataset folder ``root``."""
    root = Path(root)
    path = root / INFO_PATH
    if not path.is_file():
        if not root.exists():
            raise FileNotFoundError(f"no LeRobot dataset at {root}: the path does not exist")
        raise FileNotFoundError(f"no LeRobot dataset at {root}: {path} not found")
    try:
        info = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not valid JSON: {error}") from None
    if not isinstance(info, dict):
        raise ValueError(f"{path} is not a JSON object")
    version = info.get("codebase_version")
    if version not in SUPPORTED_VERSIONS:
        raise ValueError(
            f"{path} has codebase_version {version!r}; latent_gym reads LeRobotDataset {', '.join(SUPPORTED_VERSIONS)}"
        )
    missing = [key for key in ("fps", "features", "data_path") if key not in info]
    if missing:
        raise ValueError(f"{path} lacks {', '.join(missing)}")
    features = info["features"]
    if not isinstance(features, dict) or any(
        not isinstance(f, dict) or "dtype" not in f or "shape" not in f for f in features.values()
    ):
        raise ValueError(f"{path}: every feature needs a dtype and a shape")
    return info


def frame_shape(feature: dict) -> tuple[int, int, int]:
    """(H, W, 3) of a camera feature (LeRobot writes [H, W, C]; some hub datasets [C, H, W] with names saying so)."""
    shape = tuple(int(n) for n in feature["shape"])
    if len(shape) != 3:
        raise ValueError(f"a camera feature needs a 3-d shape, got {shape}")
    names = feature.get("names") or []
    if list(names)[:1] == ["channels"] or (shape[0] == 3 and shape[2] != 3):
        shape = (shape[1], shape[2], shape[0])
    return shape


def camera_aliases(key: str) -> tuple[str, ...]:
    """The short names a LeRobot camera key answers to (``front`` for ``observation.images.front``)."""
    return tuple({key.removeprefix(CAMERA_PREFIX), key.removeprefix("observation.")} - {key})


class LeRobotReader:
    """Episodes of a LeRobotDataset folder (v2.0, v2.1, v3.0), one at a time, as :class:`ForeignEpisode`."""

    def __init__(self, root: str | os.PathLike, camera: str | None = None):
        import pyarrow.parquet as pq

        self.root = Path(root)
        self.info = read_info(self.root)
        self.version = self.info["codebase_version"]
        self.fps = float(self.info["fps"])
        features = self.info["features"]
        cameras = tuple(key for key, feature in features.items() if feature["dtype"] in ("video", "image"))
        self.camera = resolve_camera(camera, cameras, camera_aliases, self.root)
        self.camera_dtype = features[self.camera]["dtype"]
        self.tasks = self._read_tasks()
        self.episodes = self._read_episodes()
        action = features.get(ACTION_KEY)
        shape = frame_shape(features[self.camera])
        self._cache: tuple[Path, object] | None = None
        if self.camera_dtype == "video":
            if not self.info.get("video_path"):
                raise ValueError(f"{self.root / INFO_PATH} has video features but no video_path")
            codec = (features[self.camera].get("info") or {}).get("video.codec") or self._probe_video_codec()
            pixel_format = (features[self.camera].get("info") or {}).get("video.pix_fmt", "yuv420p")
            encoding, lossy = codec, not (codec in LOSSLESS_VIDEO_CODECS and not pixel_format.startswith("yuv"))
        else:
            encoding = self._probe_image_encoding(pq)
            lossy = encoding != "png"
        self.dataset = ForeignDataset(
            format="lerobot",
            version=self.version,
            path=self.root,
            name=self.root.resolve().name,
            cameras=cameras,
            camera=self.camera,
            camera_name=self.camera.removeprefix(CAMERA_PREFIX).removeprefix("observation."),
            frame_shape=shape,
            action_dim=int(np.prod(action["shape"])) if action is not None else None,
            episode_lengths={index: int(row["length"]) for index, row in self.episodes.items()},
            fps=self.fps,
            lossy_frames=lossy,
            frame_encoding=encoding,
        )

    # ------------------------------------------------------------------------------ metadata
    def _read_tasks(self) -> dict[int, str]:
        if self.version == "v3.0":
            import pyarrow.parquet as pq

            path = self.root / "meta" / "tasks.parquet"
            table = _read_parquet(pq, path)
            # LeRobot writes a pandas frame indexed by the task text: the text is the index column.
            text = "task" if "task" in table.column_names else _pandas_index_column(table)
            if text is None or "task_index" not in table.column_names:
                raise ValueError(f"{path} has no task_index and task text columns (it has {table.column_names})")
            return dict(zip(table.column("task_index").to_pylist(), table.column(text).to_pylist()))
        return {int(row["task_index"]): str(row["task"]) for row in _read_jsonl(self.root / "meta" / "tasks.jsonl")}

    def _read_episodes(self) -> dict[int, dict]:
        if self.version != "v3.0":
            rows = _read_jsonl(self.root / "meta" / "episodes.jsonl")
            chunks = int(self.info.get("chunks_size", 1000))
            episodes = {}
            for row in rows:
                index = int(row["episode_index"])
                chunk = index // chunks
                episodes[index] = {
                    "length": int(row["length"]),
                    "tasks": list(row.get("tasks", [])),
                    "data": self.info["data_path"].format(episode_chunk=chunk, episode_index=index),
                    "video": self.info.get("video_path") or "",
                    "chunk": chunk,
                    "from_timestamp": 0.0,
                }
            return episodes
        import pyarrow.parquet as pq

        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise FileNotFoundError(f"{self.root} is a LeRobotDataset v3.0 without episode metadata (meta/episodes/*/*.parquet)")
        episodes = {}
        video = f"videos/{self.camera}/"
        for path in files:
            schema = pq.read_schema(path)
            columns = [name for name in schema.names if not name.startswith("stats/")]
            needed = ["episode_index", "length", "data/chunk_index", "data/file_index"]
            if missing := [name for name in needed if name not in columns]:
                raise ValueError(f"{path} lacks the episode columns {missing}")
            for row in _read_parquet(pq, path, columns).to_pylist():
                episodes[int(row["episode_index"])] = {
                    "length": int(row["length"]),
                    "tasks": list(row.get("tasks") or []),
                    "data": self.info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]),
                    "video": (self.info.get("video_path") or "").format(
                        video_key=self.camera,
                        chunk_index=row.get(video + "chunk_index", 0),
                        file_index=row.get(video + "file_index", 0),
                    ),
                    "from_timestamp": float(row.get(video + "from_timestamp") or 0.0),
                }
        return episodes

    def _video_file(self, index: int) -> Path:
        episode = self.episodes[index]
        if self.version == "v3.0":
            return self.root / episode["video"]
        return self.root / episode["video"].format(episode_chunk=episode["chunk"], video_key=self.camera, episode_index=index)

    def _probe_video_codec(self) -> str:
        from latent_gym.data.video_files import video_stream

        first = min(self.episodes)
        return video_stream(self._video_file(first)).codec

    def _probe_image_encoding(self, pq) -> str:
        first = min(self.episodes)
        path = self.root / self.episodes[first]["data"]
        table = _read_parquet(pq, path, [self.camera])
        if table.num_rows == 0:
            raise ValueError(f"{path} holds no rows")
        data = _image_bytes(table.column(self.camera)[0].as_py(), self.root)
        if data[:8] == b"\x89PNG\r\n\x1a\n":
            return "png"
        if data[:2] == b"\xff\xd8":
            return "jpeg"
        return "image"

    # ------------------------------------------------------------------------------ episodes
    def _rows(self, index: int):
        """The rows of episode ``index`` (pyarrow table, by frame_index), the data file read once for all its episodes."""
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        path = self.root / self.episodes[index]["data"]
        if self._cache is None or self._cache[0] != path:
            schema = pq.read_schema(path) if path.is_file() else None
            if schema is None:
                raise FileNotFoundError(f"episode {index} of {self.root}: its data file {path} does not exist")
            wanted = [*INDEX_COLUMNS, ACTION_KEY, STATE_KEY, REWARD_KEY, SUCCESS_KEY]
            if self.camera_dtype == "image":
                wanted.append(self.camera)
            if missing := [name for name in ("frame_index", "episode_index", "timestamp") if name not in schema.names]:
                raise ValueError(f"{path} lacks the columns {missing}")
            self._cache = (path, _read_parquet(pq, path, [name for name in wanted if name in schema.names]))
        table = self._cache[1]
        rows = table.filter(pc.equal(table.column("episode_index"), index))
        return rows.take(pc.sort_indices(rows.column("frame_index")))

    def read(self, index: int, image_size: int | None) -> ForeignEpisode:
        rows = self._rows(index)
        length = rows.num_rows
        expected = self.episodes[index]["length"]
        if length != expected:
            raise ValueError(
                f"episode {index} of {self.root} has {length} rows in its data file, but its metadata says {expected}"
            )
        if self.camera_dtype == "video":
            pixels = self._video_frames(index, np.asarray(rows.column("timestamp").to_pylist(), np.float64), image_size)
        else:
            pixels = self._image_frames(rows.column(self.camera).to_pylist(), image_size)
        actions = _matrix(rows, ACTION_KEY, length)
        state = _matrix(rows, STATE_KEY, length)
        rewards = _matrix(rows, REWARD_KEY, length)
        success = _matrix(rows, SUCCESS_KEY, length)
        task_indices = rows.column("task_index").to_pylist() if "task_index" in rows.column_names else []
        tasks = self.episodes[index]["tasks"]
        instruction = self.tasks.get(task_indices[0], "") if task_indices else (tasks[0] if tasks else "")
        is_success = np.zeros(length, bool)
        if success is not None:
            is_success[1:] = success[:-1, 0]
            # The last row's action has no frame after it; whether it succeeded counts for the last frame.
            is_success[-1] |= bool(success[-1, 0])
        return ForeignEpisode(
            index=index,
            pixels=pixels,
            actions=None if actions is None else actions[:-1].astype(np.float32),
            rewards=np.zeros(length - 1) if rewards is None else rewards[:-1, 0].astype(np.float64),
            is_success=is_success,
            instruction=str(instruction),
            state=None if state is None else state.astype(np.float64),
        )

    def _video_frames(self, index: int, timestamps: np.ndarray, image_size: int | None) -> np.ndarray:
        from latent_gym.data.video_files import read_video_frames

        path = self._video_file(index)
        if not path.is_file():
            raise FileNotFoundError(f"episode {index} of {self.root}: its video {path} does not exist")
        positions = np.rint((self.episodes[index]["from_timestamp"] + timestamps) * self.fps).astype(np.int64)
        if np.any(np.diff(positions) <= 0):
            raise ValueError(
                f"episode {index} of {self.root} has timestamps that do not advance by whole frames at {self.fps:g} fps"
            )
        first, last = int(positions[0]), int(positions[-1])
        frames = [_resized(frame, image_size) for frame in read_video_frames(path, first, last - first + 1, self.fps)]
        return np.stack([frames[p - first] for p in positions])

    def _image_frames(self, cells: list, image_size: int | None) -> np.ndarray:
        import cv2

        frames = []
        for cell in cells:
            data = np.frombuffer(_image_bytes(cell, self.root), np.uint8)
            image = cv2.imdecode(data, cv2.IMREAD_COLOR)
            if image is None:
                raise ValueError(f"{self.root}: a frame of {self.camera} is not an image file PNG or JPEG can decode")
            frames.append(_resized(cv2.cvtColor(image, cv2.COLOR_BGR2RGB), image_size))
        return np.stack(frames)

    def close(self) -> None:
        self._cache = None


def _resized(frame: np.ndarray, image_size: int | None) -> np.ndarray:
    return frame if image_size is None else resize_frames(frame, image_size)[0]


def _image_bytes(cell, root: Path) -> bytes:
    """The encoded image of a parquet image cell (``{"bytes", "path"}``, or a path to a file of the dataset)."""
    if isinstance(cell, dict) and cell.get("bytes"):
        return cell["bytes"]
    path = cell.get("path") if isinstance(cell, dict) else cell
    if not path:
        raise ValueError(f"{root}: an image cell holds neither bytes nor a path")
    file = Path(path) if Path(path).is_absolute() else root / path
    if not file.is_file():
        raise FileNotFoundError(f"{root}: the image {file} a frame points to does not exist")
    return file.read_bytes()


def _matrix(rows, name: str, length: int) -> np.ndarray | None:
    """Column ``name`` as a (length, d) array (a scalar column as d = 1); None if the table has no such column."""
    if name not in rows.column_names:
        return None
    import pyarrow as pa

    column = rows.column(name).combine_chunks()
    if pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type) or pa.types.is_large_list(column.type):
        values = column.flatten().to_numpy(zero_copy_only=False)
    else:
        values = column.to_numpy(zero_copy_only=False)
    return np.asarray(values).reshape(length, -1)


def _read_parquet(pq, path: Path, columns: list[str] | None = None):
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    try:
        return pq.read_table(path, columns=columns)
    except Exception as error:  # noqa: BLE001 - pyarrow raises its own types (ArrowInvalid, ...) for a corrupt file
        raise ValueError(f"cannot read the parquet file {path}: {error}") from None


def _pandas_index_column(table) -> str | None:
    metadata = (table.schema.metadata or {}).get(b"pandas")
    if not metadata:
        return None
    index = json.loads(metadata).get("index_columns") or []
    return index[0] if index and isinstance(index[0], str) else None


def _read_jsonl(path: Path) -> list[dict]:
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as error:
                raise ValueError(f"{path} line {number} is not valid JSON: {error}") from None
    return rows
