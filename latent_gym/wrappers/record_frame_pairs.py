"""RecordFramePairs: write every finished episode of an env to disk as a lossless Minari dataset."""

from __future__ import annotations

import os
import uuid

import gymnasium as gym
import numpy as np

from latent_gym.data.minari_io import EpisodeInfo, write_episode
from latent_gym.frames import is_image_space, resize_frames
from latent_gym.observations import observed_state
from latent_gym.wrappers._constant_frames import ConstantFrameWatch

PIXEL_SOURCES = ("auto", "observation", "render")


class RecordFramePairs(gym.Wrapper):
    """Record frames o_0..o_T, actions, rewards and ``info["is_success"]`` of each episode (and its
    ``info["instruction"]`` at reset, in the episode metadata).

    Frames come from the observation (key ``"pixels"``; ``camera`` picks one entry when it holds
    several cameras) or, for envs without pixel observations, from ``render()`` with
    ``render_mode="rgb_array"``. Each episode is written when it terminates or is truncated, as
    its own Minari dataset under ``path/episodes`` (see :mod:`latent_gym.data.minari_io`), so
    finished episodes survive an interruption. An episode cut short by ``reset()`` is saved as
    truncated; one still running at ``close()`` is dropped. A constant frame (every pixel equal)
    after frames that were not is warned about once (``ConstantFrameWarning``, naming the env):
    black frames are never data. With ``strip_actions=True`` the episodes are action-free: the
    actions drive the env but their values are never stored (the readers return none).

    Under a vector env, wrap each sub-env (``SyncVectorEnv([lambda: RecordFramePairs(...)])``):
    the autoreset step of ``AutoresetMode.NEXT_STEP`` reaches the sub-env as ``reset()``, so it
    starts a new episode and is never recorded as a transition. Several sub-envs, even in other
    processes, may share one ``path``.
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | os.PathLike,
        *,
        camera: str | None = None,
        task_id: str | None = None,
        image_size: int | None = None,
        pixel_source: str = "auto",
        success_key: str = "is_success",
        strip_actions: bool = False,
    ):
        """
        Args:
            env: the env to record (not a vector env).
            path: recording folder; created if missing, appended to if it exists.
            camera: camera to record where observations hold several; also the recorded camera
                name (defaults to the env's own camera name, or the first one observed).
            task_id: recorded task id (defaults to the env's spec id).
            image_size: if set, frames of another size are resized to this square side
                (area interpolation); recorded frames are then the resized ones.
            pixel_source: "observation", "render", or "auto" (observation if it has pixels).
            success_key: info key holding the success flag (Meta-World uses "success").
            strip_actions: record action-free episodes (frames, rewards, success flags,
                instruction and seed; NaN placeholder actions and ``"has_actions": false`` on disk).
        """
        if isinstance(env, gym.vector.VectorEnv):
            raise TypeError(
                "RecordFramePairs wraps a single env; under a vector env wrap each sub-env, e.g. "
                "SyncVectorEnv([lambda: RecordFramePairs(gym.make(id), path) for _ in range(n)])"
            )
        super().__init__(env)
        if pixel_source not in PIXEL_SOURCES:
            raise ValueError(f"pixel_source must be one of {PIXEL_SOURCES}, got {pixel_source!r}")
        if image_size is not None and (not isinstance(image_size, (int, np.integer)) or image_size < 8):
            raise ValueError(f"image_size must be an integer >= 8 or None, got {image_size!r}")
        self.path = os.fspath(path)
        self.image_size = None if image_size is None else int(image_size)
        self.success_key = success_key
        self.strip_actions = bool(strip_actions)
        self.pixel_source, self._pixel_key, self.camera = _choose_pixels(env, pixel_source, camera)
        spec = getattr(env, "spec", None)
        self.env_id = spec.id if spec is not None else type(env.unwrapped).__name__
        self.task_id = task_id or self.env_id
        space = env.action_space
        # Flattened once: executed actions are clipped to them every step.
        self._action_bounds = (space.low.reshape(-1), space.high.reshape(-1)) if isinstance(space, gym.spaces.Box) else None
        self._constant_frames = ConstantFrameWatch(env, type(self).__name__)
        self._writer_token = uuid.uuid4().hex[:8]
        self._episodes_written = 0
        self._episode: dict[str, list] | None = None
        self._seed: int | None = None
        self._instruction = ""
        self.last_episode_dir: str | None = None
        """Folder of the most recently written episode."""

    # ------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._episode is not None and self._episode["actions"]:
            self._episode["truncations"][-1] = True
            self._write()
        obs, info = self.env.reset(seed=seed, options=options)
        self._seed = seed
        self._instruction = str(info.get("instruction", getattr(self.env.unwrapped, "instruction", "")) or "")
        self._episode = {
            "pixels": [self._frame(obs)],
            "state": [observed_state(obs)] if self._has_state(obs) else None,
            "actions": [],
            "rewards": [],
            "terminations": [],
            "truncations": [],
            "is_success": [self._success(info)],
        }
        return obs, info

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("RecordFramePairs: call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        episode = self._episode
        episode["pixels"].append(self._frame(obs))
        if episode["state"] is not None:
            episode["state"].append(observed_state(obs))
        # Action-free: only the count of steps is kept, never the values.
        episode["actions"].append(None if self.strip_actions else self._executed_action(action))
        episode["rewards"].append(float(reward))
        episode["terminations"].append(bool(terminated))
        episode["truncations"].append(bool(truncated))
        episode["is_success"].append(self._success(info))
        if terminated or truncated:
            self._write()
        return obs, reward, terminated, truncated, info

    def close(self):
        self._episode = None
        super().close()

    # ---------------------------------------------------------------------- internals
    def _frame(self, obs) -> np.ndarray:
        if self.pixel_source == "render":
            frame = self.env.render()
        else:
            frame = obs["pixels"] if isinstance(obs, dict) else obs
            if self._pixel_key is not None:
                frame = frame[self._pixel_key]
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[-1] != 3:
            raise ValueError(f"RecordFramePairs expects HxWx3 uint8 frames, got {frame.dtype} {frame.shape}")
        self._constant_frames.check(frame[None])
        if self.image_size is not None and frame.shape[:2] != (self.image_size, self.image_size):
            return resize_frames(frame, self.image_size)[0]  # a new array: nothing the env may reuse
        # Copy: some envs reuse their render buffer between frames.
        return np.array(frame, copy=True)

    @staticmethod
    def _has_state(obs) -> bool:
        return observed_state(obs) is not None

    def _success(self, info: dict) -> bool:
        return bool(info.get(self.success_key, False))

    def _executed_action(self, action) -> np.ndarray:
        array = np.asarray(action, dtype=np.float32).reshape(-1)
        if self._action_bounds is not None:
            # Envs clip to their bounds; the clipped action is what moved the robot.
            array = np.clip(array, *self._action_bounds).astype(np.float32)
        return array

    def _write(self) -> None:
        episode, self._episode = self._episode, None
        pixels = np.stack(episode["pixels"])
        actions = None if self.strip_actions else np.stack(episode["actions"])
        action_space = self.env.action_space
        action_dim = int(np.prod(action_space.shape or (1,))) if actions is None else int(actions.shape[1])
        if not isinstance(action_space, gym.spaces.Box):
            action_space = gym.spaces.Box(-np.inf, np.inf, (action_dim,), np.float32)
        written = write_episode(
            self.path,
            pixels=pixels,
            actions=actions,
            rewards=np.asarray(episode["rewards"]),
            terminations=np.asarray(episode["terminations"]),
            truncations=np.asarray(episode["truncations"]),
            is_success=np.asarray(episode["is_success"]),
            state=None if episode["state"] is None else np.stack(episode["state"]),
            seed=self._seed,
            info=EpisodeInfo(self.env_id, self.task_id, self.camera, tuple(pixels.shape[1:]), action_dim, self._instruction),
            action_space=action_space,
            env_spec=getattr(self.env, "spec", None),
            writer_token=self._writer_token,
            counter=self._episodes_written,
        )
        self._episodes_written += 1
        self.last_episode_dir = os.fspath(written)


def _choose_pixels(env: gym.Env, pixel_source: str, camera: str | None) -> tuple[str, str | None, str]:
    """(source, key inside obs["pixels"] or None, camera name) for this env."""
    space = env.observation_space
    pixels = space.spaces.get("pixels") if isinstance(space, gym.spaces.Dict) else None
    if pixels is None and is_image_space(space):
        pixels = space
    if pixel_source == "auto":
        pixel_source = "observation" if pixels is not None else "render"
    own_cameras = getattr(getattr(env.unwrapped, "camera_config", None), "names", ())
    if pixel_source == "render":
        if env.render_mode != "rgb_array":
            raise ValueError(
                f"RecordFramePairs needs pixel observations (a 'pixels' key) or render_mode='rgb_array'; "
                f"{env} has observation space {space} and render_mode {env.render_mode!r}"
            )
        return "render", None, camera or (own_cameras[0] if own_cameras else "render")
    if pixels is None:
        raise ValueError(f"pixel_source='observation' but {env} has no 'pixels' observation (space: {space})")
    if isinstance(pixels, gym.spaces.Dict):
        names = list(pixels.spaces)
        if camera is not None and camera not in names:
            raise ValueError(f"camera {camera!r} is not among the observed cameras {names}")
        key = camera or names[0]
        return "observation", key, key
    return "observation", None, camera or (own_cameras[0] if own_cameras else "pixels")
