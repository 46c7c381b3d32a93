"""robomimic and LIBERO HDF5 files: reading their demonstrations.

Both lay a file out as robomimic does::

    data/                       attrs: env_args (JSON: env_name, env_kwargs.control_freq, ...)
      demo_<k>/                 one demonstration
        obs/<key>               (N, ...) per step; cameras are (N, H, W, 3) uint8
        next_obs/<key>          (N, ...) one step ahead (robomimic's image datasets have it)
        actions                 (N, d_a)
        rewards, dones          (N,)
    mask/<filter>               demo names of a split (robomimic)

LIBERO adds ``data.attrs["problem_info"]`` (JSON with the task's ``language_instruction``; a file
is one task) and names its cameras ``agentview_rgb`` / ``eye_in_hand_rgb`` where robomimic says
``agentview_image`` / ``robot0_eye_in_hand_image``: ``--camera agentview`` finds either.
LIBERO's files also say ``macros_image_convention = "opengl"``: robosuite stored the frames bottom
row first, and the reader turns them upright (latent_gym's frames are top row first).

A demo with ``next_obs`` gives N + 1 frames (``obs`` then the last ``next_obs``) and all N
actions; one without gives N frames and the first N - 1 actions (the last action's outcome is
not in the file).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np

from latent_gym.data.foreign_episodes import ForeignDataset, ForeignEpisode, resolve_camera
from latent_gym.frames import resize_frames

_DEMO = re.compile(r"^demo_(\d+)$")
CAMERA_SUFFIXES = ("_image", "_rgb")
"""What robomimic (``agentview_image``) and LIBERO (``agentview_rgb``) append to a camera's name."""


def camera_aliases(key: str) -> tuple[str, ...]:
    """The short names a camera key answers to: ``agentview`` for ``agentview_image`` or
    ``agentview_rgb``, and ``eye_in_hand`` for ``robot0_eye_in_hand_image``."""
    names = set()
    for suffix in CAMERA_SUFFIXES:
        if key.endswith(suffix):
            short = key.removesuffix(suffix)
            names |= {short, short.removeprefix("robot0_")}
    return tuple(names - {key})


def _attribute(group, name: str):
    value = group.attrs.get(name)
    return value.decode() if isinstance(value, bytes) else value


def _json_attribute(group, name: str, where: Path) -> dict:
    text = _attribute(group, name)
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except (TypeError, json.JSONDecodeError):
        raise ValueError(f"{where}: data.attrs[{name!r}] is not valid JSON") from None
    return value if isinstance(value, dict) else {}


class RobomimicReader:
    """Demonstrations of a robomimic or LIBERO HDF5 file, one at a time, as :class:`ForeignEpisode`."""

    def __init__(self, path: str | os.PathLike, camera: str | None = None):
        import h5py

        self.path = Path(path)
        if self.path.is_dir():
            hint = " (a LeRobotDataset? use --from lerobot)" if (self.path / "meta" / "info.json").is_file() else ""
            raise IsADirectoryError(f"{self.path} is a folder; a robomimic or LIBERO dataset is one .hdf5 file{hint}")
        if not self.path.is_file():
            raise FileNotFoundError(f"no robomimic HDF5 file at {self.path}: the path does not exist")
        try:
            self.file = h5py.File(self.path, "r")
        except OSError as error:
            raise ValueError(f"cannot open {self.path} as an HDF5 file: {error}") from None
        try:
            self._describe(camera)
        except BaseException:
            self.file.close()
            raise

    def _describe(self, camera: str | None) -> None:
        import h5py

        data = self.file.get("data")
        if data is None or not hasattr(data, "keys"):
            raise ValueError(f"{self.path} is not a robomimic file: it has no 'data' group of demos")
        self.demos = {int(match.group(1)): name for name in data.keys() if (match := _DEMO.match(name))}
        if not self.demos:
            raise ValueError(f"{self.path} holds no demos (no data/demo_<k> groups)")
        first = data[self.demos[min(self.demos)]]
        if "obs" not in first:
            raise ValueError(f"{self.path}: data/{self.demos[min(self.demos)]} has no obs group")
        observations = first["obs"]
        cameras = tuple(
            key
            for key in sorted(observations)
            if isinstance(observations[key], h5py.Dataset)
            and observations[key].dtype == np.uint8
            and observations[key].ndim == 4
            and observations[key].shape[-1] == 3
        )
        self.camera = resolve_camera(camera, _default_first(cameras), camera_aliases, self.path)
        problem = _json_attribute(data, "problem_info", self.path)
        env_args = _json_attribute(data, "env_args", self.path)
        control_freq = (env_args.get("env_kwargs") or {}).get("control_freq")
        self.instruction = str(problem.get("language_instruction", "") or _attribute(data, "language_instruction") or "")
        # robosuite's OpenGL convention stores the bottom row first (LIBERO's files say so).
        self.upside_down = _attribute(data, "macros_image_convention") == "opengl"
        self.action_dim = int(np.prod(first["actions"].shape[1:])) if "actions" in first else None
        self.has_next = {
            index: "next_obs" in data[name] and self.camera in data[name]["next_obs"] for index, name in self.demos.items()
        }
        lengths = {}
        for index, name in self.demos.items():
            demo = data[name]
            if "obs" not in demo or self.camera not in demo["obs"]:
                raise ValueError(f"{self.path}: data/{name} has no obs/{self.camera}")
            lengths[index] = int(demo["obs"][self.camera].shape[0]) + int(self.has_next[index])
        libero = "problem_info" in data.attrs
        name = problem.get("problem_name") or env_args.get("env_name") or self.path.stem
        self.dataset = ForeignDataset(
            format="robomimic",
            version="libero" if libero else "robomimic",
            path=self.path,
            name=str(name),
            cameras=cameras,
            camera=self.camera,
            camera_name=self.camera,
            frame_shape=tuple(int(n) for n in observations[self.camera].shape[1:]),
            action_dim=self.action_dim,
            episode_lengths=lengths,
            fps=float(control_freq) if control_freq else None,
            lossy_frames=False,
            frame_encoding="raw",
        )

    def read(self, index: int, image_size: int | None) -> ForeignEpisode:
        demo = self.file["data"][self.demos[index]]
        try:
            frames = demo["obs"][self.camera][()]
            if self.has_next[index]:
                frames = np.concatenate([frames, demo["next_obs"][self.camera][-1:]])
            steps = len(frames) - 1
            actions = demo["actions"][()] if "actions" in demo else None
            rewards = demo["rewards"][()] if "rewards" in demo else np.zeros(steps)
        except (OSError, KeyError) as error:
            raise ValueError(f"cannot read data/{self.demos[index]} of {self.path}: {error}") from None
        if actions is not None and len(actions) < steps:
            raise ValueError(f"data/{self.demos[index]} of {self.path} has {len(actions)} actions for {steps + 1} frames")
        if self.upside_down:
            frames = frames[:, ::-1]
        pixels = np.ascontiguousarray(frames) if image_size is None else resize_frames(frames, image_size)
        return ForeignEpisode(
            index=index,
            pixels=np.ascontiguousarray(pixels),
            actions=None if actions is None else np.asarray(actions[:steps], np.float32).reshape(steps, -1),
            rewards=np.asarray(rewards[:steps], np.float64).reshape(-1),
            is_success=np.zeros(steps + 1, bool),
            instruction=self.instruction,
        )

    def close(self) -> None:
        self.file.close()


def _default_first(cameras: tuple[str, ...]) -> tuple[str, ...]:
    """The cameras with the usual third-person view (``agentview_*``) first, as the default."""
    return tuple(sorted(cameras, key=lambda key: (not key.startswith("agentview"), key)))
