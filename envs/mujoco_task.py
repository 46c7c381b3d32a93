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

from latent_gym.envs import perturbations as pert
from latent_gym.envs.rendering import TaskRenderer
from latent_gym.observations import PIXEL_OBS_TYPES, STATE_KEY_BY_OBS_TYPE

OBS_TYPES = (*PIXEL_OBS_TYPES, "state")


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
            f"action must have shape {space.shape} (bounds {space.low.min():g}..{space.high.max():g}), got shape {array.shape}"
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
    instructions: ClassVar[tuple[str, ...]] = ()
    """The task's instruction: ``instructions[0]`` is the canonical one, the rest paraphrases
    (the ``instruction`` kwarg picks one by index; the ``language`` perturbation draws from them).
    Every registered task declares at least one."""
    long_horizon: ClassVar[bool] = False
    """Whether the task chains several sub-tasks (the ``franka-long`` suite lists these)."""
    clutter_region: ClassVar[tuple[tuple[float, float], tuple[float, float]] | None] = None
    """((x_min, x_max), (y_min, y_max)) of the table top (z = 0) where ``layout`` puts distractors."""
    backdrop: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]] | None] = None
    """(centre, half size) of the wall box that ``background`` >= 2 adds behind the scene."""

    def __init__(
        self,
        obs_type: str = "pixels",
        cameras: str | tuple[str, ...] | list[str] | None = None,
        image_size: int = 128,
        render_mode: str | None = None,
        terminate_on_success: bool = True,
        high_quality_render: bool = False,
        instruction: int | None = None,
        camera: int = 0,
        robot_init: int = 0,
        noise: int = 0,
        language: int = 0,
        layout: int = 0,
        light: int = 0,
        background: int = 0,
    ):
        """
        Args:
            obs_type: ``"pixels"``, ``"pixels_state"`` (keys ``pixels``, ``state``),
                ``"pixels_agent_pos"`` (keys ``pixels``, ``agent_pos``: LeRobot's convention, the
                same vector) or ``"state"``.
            cameras: camera name(s) to observe (default: the task's default camera).
            image_size: square image side in pixels.
            render_mode: None or ``"rgb_array"``.
            terminate_on_success: end the episode (``terminated``) on success.
            high_quality_render: shadows, multisampling and high-poly meshes (slow on a CPU).
            instruction: index into ``instructions`` of the instruction to use (default 0, the
                canonical one); not combinable with ``language``.
            camera, robot_init, noise, language, layout, light, background: perturbation levels
                0 (none) .. 3, see :mod:`latent_gym.envs.perturbations`.
        """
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
        self.perturbations = pert.PerturbationLevels(
            camera=camera,
            robot_init=robot_init,
            noise=noise,
            language=language,
            layout=layout,
            light=light,
            background=background,
        )
        if not self.instructions:
            raise TypeError(
                f"{type(self).__name__} declares no instructions; every task sets "
                "instructions: ClassVar[tuple[str, ...]] = (canonical, paraphrase, ...)"
            )
        if instruction is not None:
            count = len(self.instructions)
            if isinstance(instruction, bool) or not isinstance(instruction, (int, np.integer)) or not 0 <= instruction < count:
                raise ValueError(
                    f"instruction must be an index 0..{count - 1} into {type(self).__name__}.instructions, got {instruction!r}"
                )
            if language:
                raise ValueError(
                    f"pass either instruction={instruction!r} or the language perturbation (language={language!r}), not both"
                )
        if self.perturbations.layout and self.clutter_region is None:
            raise ValueError(f"{type(self).__name__} defines no clutter_region, so layout={layout!r} is not available")
        self._instruction_index = 0 if instruction is None else int(instruction)
        self.instruction: str = self.instructions[self._instruction_index]
        """The episode's instruction (``info["instruction"]`` at reset)."""
        self._perturbation_rngs: dict[str, np.random.Generator] | None = None
        self._noise_key = 0
        self._frame_index = 0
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
        self._view_renderer: TaskRenderer | None = None  # render_view's, made on its first call only
        self._perturbation_state = pert.PerturbationState(self.model, self.perturbations) if self.perturbations.active() else None
        self.observation_space = self._make_observation_space()

    # ----------------------------------------------------------------- hooks for subclasses
    def _build_model(self, high_quality_render: bool) -> mujoco.MjModel:
        raise NotImplementedError

    def _state_vector(self) -> np.ndarray:
        """Proprioceptive state returned under key ``"state"``."""
        raise NotImplementedError

    def _object_state(self) -> np.ndarray:
        """Task-object state that ``obs_type="state"`` appends to the proprioceptive state.

        Without pixels, an agent must be told where the objects are; pixel observations keep
        ``"state"`` proprioceptive only. Empty by default.
        """
        return np.empty(0)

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
    def perturbation_mjcf(self) -> pert.SceneAdditions:
        """MJCF assets and bodies the perturbations add to the scene (empty strings if none).

        Task families include it when they build their model (distractors, backdrop wall, pattern
        material); ``.attach_to(spec)`` adds it to an ``MjSpec``.
        """
        return pert.scene_additions(self.perturbations, self.backdrop)

    def robot_init_offset(self, size: int) -> np.ndarray:
        """Offsets (rad) the ``robot_init`` perturbation adds to ``size`` initial arm joint angles.

        Zeros at level 0; drawn from the perturbation's own generator, so the task's
        ``np_random`` stream is untouched. Task families add it where they set the home pose.
        """
        level = self.perturbations.robot_init
        if not level or self._perturbation_rngs is None:
            return np.zeros(size)
        half_width = pert.MAGNITUDES.of("robot_init", level).joint_noise
        return self._perturbation_rngs["robot_init"].uniform(-half_width, half_width, size)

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
        mujoco.mj_forward(self.model, self.data)
        if self.obs_type == "state":
            return spaces.Box(-np.inf, np.inf, (self._low_dim_state().shape[0],), np.float64)
        state = spaces.Box(-np.inf, np.inf, (self._state_vector().shape[0],), np.float64)
        if self.obs_type == "pixels":
            return spaces.Dict({"pixels": pixels})
        return spaces.Dict({"pixels": pixels, STATE_KEY_BY_OBS_TYPE[self.obs_type]: state})

    def _low_dim_state(self) -> np.ndarray:
        """The ``obs_type="state"`` observation: proprioception followed by the task objects' state."""
        return np.concatenate((self._state_vector(), self._object_state()))

    def render_camera(self, camera: str) -> np.ndarray:
        """Render one camera as an HxWx3 uint8 image (top row first)."""
        if self._renderer is None:
            self._renderer = TaskRenderer(self.model, self.camera_config.image_size)
        image = self._renderer.render(self.data, camera)
        if self.perturbations.noise:
            # One generator per (episode, frame, camera): render() repeats the observed frame exactly.
            index = (
                self.camera_config.names.index(camera) if camera in self.camera_config.names else len(self.camera_config.names)
            )
            rng = np.random.default_rng([self._noise_key, self._frame_index, index])
            image = pert.add_sensor_noise(image, pert.MAGNITUDES.of("noise", self.perturbations.noise).sigma, rng)
        return image

    def render_view(self, size: int) -> dict[str, np.ndarray]:
        """The observed cameras at ``size`` x ``size`` px, for watching (evaluation videos), by camera name.

        A second renderer of that size draws them, so the observations keep their own size and
        renderer and an env that is never watched pays nothing; no sensor noise (it is the observation's).
        """
        if self._view_renderer is not None and self._view_renderer.size != size:
            self._view_renderer.close()
            self._view_renderer = None
        if self._view_renderer is None:
            visual = self.model.vis.global_  # the offscreen buffer bounds a renderer's size
            visual.offwidth, visual.offheight = max(visual.offwidth, size), max(visual.offheight, size)
            self._view_renderer = TaskRenderer(self.model, size)
        return {name: self._view_renderer.render(self.data, name) for name in self.camera_config.names}

    def _pixels(self):
        names = self.camera_config.names
        if len(names) == 1:
            return self.render_camera(names[0])
        return {name: self.render_camera(name) for name in names}

    def _observation(self):
        if self.obs_type == "state":
            return self._low_dim_state()
        obs = {"pixels": self._pixels()}
        if self.obs_type in STATE_KEY_BY_OBS_TYPE:
            obs[STATE_KEY_BY_OBS_TYPE[self.obs_type]] = self._state_vector().copy()
        return obs

    # ---------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._perturbation_rngs is None:
            self._perturbation_rngs = pert.axis_generators(seed)
        rngs, state = self._perturbation_rngs, self._perturbation_state
        mujoco.mj_resetData(self.model, self.data)
        if state is not None:
            state.apply_appearance(self.model, rngs)
            self._upload_textures(state.changed_textures)
        self._reset_task()
        if state is not None:
            state.apply_layout(self.model, self.data, rngs["layout"], self.clutter_region)
        mujoco.mj_forward(self.model, self.data)
        self._contact_pairs = None
        self._frame_index = 0
        if self.perturbations.noise:
            self._noise_key = int(rngs["noise"].integers(2**63))
        if self.perturbations.language:
            self.instruction = pert.reword_instruction(self.instructions, self.perturbations.language, rngs["language"])
        success = self._is_success()
        info = {"is_success": bool(success), "instruction": self.instruction, **self._task_info()}
        return self._observation(), info

    def _upload_textures(self, textures: list[int]) -> None:
        # A live renderer holds its own copy of the textures; a new one reads them from the model.
        for renderer in (self._renderer, self._view_renderer):
            if renderer is not None and textures:
                renderer.upload_textures(self.model, textures)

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
        self._frame_index += 1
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
        for renderer in (self._renderer, self._view_renderer):
            if renderer is not None:
                renderer.close()
        self._renderer = self._view_renderer = None
        super().close()
