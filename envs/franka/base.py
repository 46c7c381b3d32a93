"""Shared base of the Franka Panda tasks: scene, controller, state vector and reset."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from gymnasium import spaces

from latent_gym.envs.franka.controller import (
    FINGER_JOINTS,
    FINGER_TRAVEL,
    DifferentialIKController,
    EndEffectorControlConfig,
    contiguous_index,
    norm,
)
from latent_gym.envs.franka.experts import HumanMotionConfig, Waypoint, WaypointExpert
from latent_gym.envs.franka.scene import CAMERA_NAMES, Props, build_model
from latent_gym.envs.mujoco_task import MujocoTaskEnv

HOME_QPOS = np.array([0.0, -0.2927, 0.0, -2.3839, 0.0, 0.5212, 0.0])
"""Arm joints with the tool 0.30 m above the table at x = 0.45 m, pointing down, fingers closing along y
(found with ``controller.solve_home_qpos``)."""


def closeness(distance: float, scale: float = 10.0) -> float:
    """Shaped-reward term: 1 at distance 0, falling smoothly towards 0 (``scale`` per metre)."""
    return float(1.0 - np.tanh(scale * distance))


def unit_clip(value: float) -> float:
    """``float(np.clip(value, 0, 1))`` for a finite scalar, without numpy's per-call overhead."""
    return float(min(max(value, 0.0), 1.0))


class FrankaTaskEnv(MujocoTaskEnv):
    """A Panda at a table with 7-D end-effector delta actions (see ``controller.py``).

    Observation ``"state"`` (15 values): tool position (3, m), tool orientation quaternion
    (4, w x y z), gripper opening (1, m between the finger pads), arm joint angles (7, rad).
    """

    available_cameras: ClassVar[tuple[str, ...]] = CAMERA_NAMES
    default_camera: ClassVar[str] = "front"
    # Perturbation hooks (SUITE): where `layout` puts distractors, where `background` puts a wall.
    clutter_region: ClassVar[tuple[tuple[float, float], tuple[float, float]]] = ((0.28, 0.75), (-0.32, 0.32))
    backdrop: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]]] = ((-0.75, 0.0, 0.4), (0.02, 1.8, 1.2))

    def __init__(self, *, control: EndEffectorControlConfig | None = None, robot_init_noise: float = 0.02, **kwargs):
        """``kwargs`` are MujocoTaskEnv's: obs_type, cameras, image_size, render_mode,
        terminate_on_success, high_quality_render.

        Args:
            control: action scaling and gains of the end-effector controller.
            robot_init_noise: half-width (rad) of the uniform noise on the home joint angles at reset.
        """
        if not (np.isfinite(robot_init_noise) and robot_init_noise >= 0):
            raise ValueError(f"robot_init_noise must be a non-negative number of radians, got {robot_init_noise!r}")
        self.control_config = control or EndEffectorControlConfig()
        self.robot_init_noise = float(robot_init_noise)
        # Per instance: a shared class-level space would share its sampling RNG between envs.
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        super().__init__(**kwargs)

    # ------------------------------------------------------------------ hooks for tasks
    def _props(self) -> Props:
        """The task's objects as MJCF fragments."""
        raise NotImplementedError

    def _place_objects(self) -> None:
        """Randomize object poses with ``self.np_random`` (arm already at home)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ MujocoTaskEnv hooks
    def _build_model(self, high_quality_render: bool) -> mujoco.MjModel:
        props = self._props()
        extra = self.perturbation_mjcf()  # perturbation distractors/backdrop (SUITE); empty by default
        props = Props(props.worldbody + extra.worldbody, props.assets + extra.assets, props.contact)
        model = build_model(props, high_quality_render)
        self.controller = DifferentialIKController(model, HOME_QPOS, self.control_config)
        self._finger_qpos = np.array([model.joint(name).qposadr[0] for name in FINGER_JOINTS])
        self._finger_slice = contiguous_index(self._finger_qpos)  # a view per step instead of a fancy-indexed copy
        self._pad_geoms = (model.geom("left_pad").id, model.geom("right_pad").id)
        self._geom_body = model.geom_bodyid.tolist()  # Python ints: the contact scan below is a plain loop
        return model

    def _state_vector(self) -> np.ndarray:
        # Filled in place (the base class copies it into the observation): cheaper than concatenate.
        state = np.empty(15)
        site = self.controller.site_id
        state[:3] = self.data.site_xpos[site]
        mujoco.mju_mat2Quat(state[3:7], self.data.site_xmat[site])
        state[7] = self.gripper_opening()
        state[8:] = self.data.qpos[self.controller.qpos_slice]
        return state

    def _object_state(self) -> np.ndarray:
        tool = self._tool_position()
        parts = []
        for name in self.object_bodies:
            body = self.body_id(name)
            position = self.data.xpos[body]
            parts += [position, self.data.xquat[body], position - tool]
        return np.concatenate(parts) if parts else np.empty(0)

    def _reset_task(self) -> None:
        noise = self.np_random.uniform(-self.robot_init_noise, self.robot_init_noise, size=HOME_QPOS.shape)
        self.data.qpos[self.controller.qpos_index] = HOME_QPOS + noise + self.robot_init_offset(HOME_QPOS.size)
        self.data.qpos[self._finger_qpos] = FINGER_TRAVEL
        self._place_objects()
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset(self.data, gripper=-1.0)

    def _apply_action(self, action: np.ndarray) -> None:
        self.controller.apply(self.data, action)
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)

    # ------------------------------------------------------------------ helpers for tasks and experts
    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, 3x3 rotation) of the tool centre point in the base frame."""
        return self.controller.tool_pose(self.data)

    def _body_xpos(self, body: str) -> np.ndarray:
        """Read-only view of ``body``'s world position (rewards and checks: no copy per call)."""
        return self.data.xpos[self.body_id(body)]

    def _tool_position(self) -> np.ndarray:
        """Read-only view of the tool position (rewards: no copy of the full pose per step)."""
        return self.data.site_xpos[self.controller.site_id]

    def tool_upright(self) -> float:
        """1 with the tool pointing straight down (its grasping pose), 0 pointing up."""
        return 0.5 * (1.0 - float(self.data.site_xmat[self.controller.site_id][8]))

    def reach_reward(self, target) -> float:
        """0..1 for bringing the tool to ``target``: ``closeness`` at 5/m (still sloped 30 cm away,
        where the tool starts) times :meth:`tool_upright` (random rotations tip the hand over)."""
        distance = norm(self._tool_position() - target)
        return closeness(distance, 5.0) * self.tool_upright()

    def gripper_opening(self) -> float:
        """Distance between the finger pads in metres (0 closed, 0.08 fully open)."""
        return float(self.data.qpos[self._finger_slice].sum())

    def squeezing(self, margin: float = 0.01) -> bool:
        """The gripper is commanded at least ``margin`` (m) narrower than it is open: its fingers press on
        what stops them (a firm grasp), rather than resting against it at the commanded width."""
        target = 2 * float(self.data.ctrl[self.controller.finger_actuators[0]])  # both fingers track one target
        return target <= self.gripper_opening() - margin

    def grasping(self, body_name: str) -> bool:
        """Both finger pads touch ``body_name`` (from the base's per-step cached contact pairs)."""
        # A plain loop over the (few) contacts is cheaper than building numpy masks every step.
        body, geom_body = self.body_id(body_name), self._geom_body
        left, right = self._pad_geoms
        touching_left = touching_right = False
        for geom1, geom2 in self.contact_pairs():
            # A contact counts when one side is the pad and the other belongs to the body.
            if geom_body[geom2] == body:
                touching_left |= geom1 == left
                touching_right |= geom1 == right
            if geom_body[geom1] == body:
                touching_left |= geom2 == left
                touching_right |= geom2 == right
        return touching_left and touching_right

    def expert_plan(self, phase: int) -> Waypoint | None:
        """The scripted expert's tool target for ``phase`` given the current state (``None`` = plan done)."""
        raise NotImplementedError

    def make_expert(
        self, noise: float = 0.0, seed: int | None = None, style: str = "human", motion: HumanMotionConfig | None = None
    ) -> WaypointExpert:
        """Scripted expert tracking ``expert_plan``: ``style`` "human" (teleoperation pace) or "fast"
        (at the action limit); ``motion`` tunes the human pace (see ``experts.HumanMotionConfig``)."""
        return WaypointExpert(self, noise=noise, seed=seed, style=style, motion=motion)
