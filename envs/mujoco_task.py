"""Shared machinery of latent_gym's MuJoCo tasks: observations, cameras, rendering, checks.

A task subclasses :class:`MujocoTaskEnv` and supplies the scene, the controller and the task
logic; this base turns them into a Gymnasium 1.x env with pixel/state observations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from latent_gym.envs.rendering import TaskRenderer

OBS_TYPES = ("pixels", "pixels_state", "state")


@dataclass(frozen=True)
class CameraConfig:
    """Which cameras to render and at what size."""

    names: tuple[str, ...]
    """Camera names in the MJCF model; the first is also what ``render()`` returns."""
    image_size: int
    """Square image side in pixels (height = width)."""


def validate_action(action: Any, space: spaces.Box, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Return ``action`` as float64 clipped to ``space``; raise ValueError on bad input.

    ``bounds``: optional ``(space.low, space.high)`` already as float64 (saves a mixed-dtype clip per step).
    """
    array = np.asarray(action, dtype=np.float64)
    if array.shape != space.shape:
        raise ValueError(
            f"action must have shape {space.shape} (bounds {space.low.min():g}..{space.high.max():g}), "
            f"got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite, got {array.tolist()}")
    low, high = (space.low, space.high) if bounds is None else bounds
    # Same values as np.clip for finite input, without its dispatch overhead (runs every step).
    return np.minimum(np.maximum(array, low), high)


class MujocoTaskEnv(gym.Env):
    """Base class for a MuJoCo manipulation task with pixel and/or state observations.

    Subclasses set the class attributes and implement the ``_``-prefixed hooks below.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 20}
    available_cameras: ClassVar[tuple[str, ...]] = ()
    default_camera: ClassVar[str] = ""
    control_dt: ClassVar[float] = 0.05
    """Seconds per env step; ``metadata["render_fps"]`` must equal ``1 / control_dt``."""

    def __init__(
        self,
        obs_type: str = "pixels",
        cameras: str | tuple[str, ...] | list[str] | None = None,
        image_size: int = 128,
        render_mode: str | None = None,
        terminate_on_success: bool = True,
        high_quality_render: bool = False,
    ):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {obs_type!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(image_size, (int, np.integer)) or image_size < 16:
            raise ValueError(f"image_size must be an integer >= 16, got {image_size!r}")
        names = (self.default_camera,) if cameras is None else ((cameras,) if isinstance(cameras, str) else tuple(cameras))
        unknown = [name for name in names if name not in self.available_cameras]
        if not names or unknown:
            raise ValueError(f"unknown camera(s) {unknown or names!r}; available: {self.available_cameras}")
        self.obs_type = obs_type
        self.camera_config = CameraConfig(names=names, image_size=int(image_size))
        self.render_mode = render_mode
        self.terminate_on_success = terminate_on_success
        self.high_quality_render = high_quality_render

        self._body_ids: dict[str, int] = {}
        self._contact_pairs: set[tuple[int, int]] | None = None
        self.model = self._build_model(high_quality_render)
        if not high_quality_render:
            # The shadow map and multisampling dominate CPU (llvmpipe) render time.
            self.model.vis.quality.shadowsize = 0
            self.model.vis.quality.offsamples = 0
        self.data = mujoco.MjData(self.model)
        self.n_substeps = int(round(self.control_dt / self.model.opt.timestep))
        if abs(self.n_substeps * self.model.opt.timestep - self.control_dt) > 1e-9:
            raise ValueError(f"control_dt {self.control_dt} is not a multiple of timestep {self.model.opt.timestep}")
        self._renderer: TaskRenderer | None = None
        self.observation_space = self._make_observation_space()

    # ----------------------------------------------------------------- hooks for subclasses
    def _build_model(self, high_quality_render: bool) -> mujoco.MjModel:
        raise NotImplementedError

    def _state_vector(self) -> np.ndarray:
        """Proprioceptive state returned under key ``"state"``."""
        raise NotImplementedError

    def _reset_task(self) -> None:
        """Put robot and objects in their initial state, randomizing with ``self.np_random``."""
        raise NotImplementedError

    def _apply_action(self, action: np.ndarray) -> None:
        """Advance the simulation by one control step (``self.n_substeps`` physics steps)."""
        raise NotImplementedError

    def _reward(self) -> float:
        raise NotImplementedError

    def _is_success(self) -> bool:
        raise NotImplementedError

    def _task_info(self) -> dict[str, Any]:
        """Extra per-step info entries."""
        return {}

    # ----------------------------------------------------------------- helpers for tasks
    def set_free_body(self, body: str, position, yaw: float = 0.0) -> None:
        """Place a free-jointed body at ``position`` rotated by ``yaw`` about z, at rest."""
        joint = self.model.body(body).jntadr[0]
        qpos_address, dof_address = self.model.jnt_qposadr[joint], self.model.jnt_dofadr[joint]
        self.data.qpos[qpos_address : qpos_address + 3] = position
        self.data.qpos[qpos_address + 3 : qpos_address + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.data.qvel[dof_address : dof_address + 6] = 0.0

    def body_id(self, body: str) -> int:
        """Model id of ``body`` (cached: rewards and success checks ask by name every step)."""
        if body not in self._body_ids:
            self._body_ids[body] = self.model.body(body).id
        return self._body_ids[body]

    def body_position(self, body: str) -> np.ndarray:
        """World position of ``body`` (as of the last forward pass)."""
        return self.data.xpos[self.body_id(body)].copy()

    def body_geoms(self, body: str) -> frozenset[int]:
        """Geom ids of a body (not its children)."""
        return frozenset(np.flatnonzero(self.model.geom_bodyid == self.body_id(body)).tolist())

    def contact_pairs(self) -> set[tuple[int, int]]:
        """Geom id pairs (smaller id first) in contact now.

        Computed once per physics state (success, reward and experts all ask); ``reset`` and
        ``step`` drop it once the simulation has moved on.
        """
        if self._contact_pairs is None:
            contact = self.data.contact  # already ``ncon`` long
            first, second = contact.geom1, contact.geom2
            self._contact_pairs = set(zip(np.minimum(first, second).tolist(), np.maximum(first, second).tolist()))
        return self._contact_pairs

    @staticmethod
    def touching(pairs: set[tuple[int, int]], geoms_a, geoms_b) -> bool:
        """Whether any geom of ``geoms_a`` touches any geom of ``geoms_b`` in ``pairs``."""
        return any((min(a, b), max(a, b)) in pairs for a in geoms_a for b in geoms_b)

    # ------------------------------------------------------------------------ observations
    def _make_observation_space(self) -> spaces.Space:
        size = self.camera_config.image_size
        image = spaces.Box(0, 255, (size, size, 3), np.uint8)
        pixels = image if len(self.camera_config.names) == 1 else spaces.Dict({n: image for n in self.camera_config.names})
        state_size = self._state_size()
        state = spaces.Box(-np.inf, np.inf, (state_size,), np.float64)
        if self.obs_type == "state":
            return state
        if self.obs_type == "pixels":
            return spaces.Dict({"pixels": pixels})
        return spaces.Dict({"pixels": pixels, "state": state})

    def _state_size(self) -> int:
        mujoco.mj_forward(self.model, self.data)
        return int(self._state_vector().shape[0])

    def render_camera(self, camera: str) -> np.ndarray:
        """Render one camera as an HxWx3 uint8 image (top row first)."""
        if self._renderer is None:
            self._renderer = TaskRenderer(self.model, self.camera_config.image_size)
        return self._renderer.render(self.data, camera)

    def _pixels(self):
        names = self.camera_config.names
        if len(names) == 1:
            return self.render_camera(names[0])
        return {name: self.render_camera(name) for name in names}

    def _observation(self):
        if self.obs_type == "state":
            return self._state_vector().copy()
        obs = {"pixels": self._pixels()}
        if self.obs_type == "pixels_state":
            obs["state"] = self._state_vector().copy()
        return obs

    # ---------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self._reset_task()
        mujoco.mj_forward(self.model, self.data)
        self._contact_pairs = None
        success = self._is_success()
        return self._observation(), {"is_success": bool(success), **self._task_info()}

    def _action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """float64 copies of the action space's bounds, refreshed if the space is replaced."""
        space = self.action_space
        cached = getattr(self, "_cached_action_bounds", None)
        if cached is None or cached[0] is not space:
            cached = (space, (space.low.astype(np.float64), space.high.astype(np.float64)))
            self._cached_action_bounds = cached
        return cached[1]

    def step(self, action):
        action = validate_action(action, self.action_space, self._action_bounds())
        self._apply_action(action)
        self._contact_pairs = None
        success = bool(self._is_success())
        reward = float(self._reward())
        terminated = success and self.terminate_on_success
        info = {"is_success": success, **self._task_info()}
        return self._observation(), reward, terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.render_camera(self.camera_config.names[0])

    def close(self):
        # Closing explicitly avoids EGL errors when renderers are collected at exit.
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
