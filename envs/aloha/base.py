"""Shared machinery of the dual-arm ALOHA tasks: 14-D joint position control at 50 Hz.

Action = 14 absolute targets ``[left 6 joints, left gripper, right 6 joints, right gripper]``;
joint targets in radians bounded by the model's joint limits, grippers normalized to
``[0, 1]`` (0 closed, 1 open). State = the same 14 quantities measured, then their 14 velocities.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import spaces

from latent_gym.envs.aloha.scene import (
    CAMERA_NAMES,
    HOME_ARM_QPOS,
    HOME_GRIPPER,
    SIDES,
    ArmIndex,
    build_scene,
    finger_to_gripper,
    gripper_to_finger,
)
from latent_gym.envs.mujoco_task import MujocoTaskEnv

FINGER_TRAVEL = gripper_to_finger(1.0) - gripper_to_finger(0.0)


class AlohaTaskEnv(MujocoTaskEnv):
    """Base class of the ALOHA tasks.

    A task follows the same recipe as the Franka tasks: ``_props()`` names what the scene adds
    (here a props file in ``latent_gym/assets/aloha``), ``_place_objects()`` randomizes it at
    reset, ``_is_success()`` / ``_reward()`` score it, ``expert_plan()`` gives the scripted
    expert's waypoints, and ``instructions`` says the task in words.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}
    available_cameras: ClassVar[tuple[str, ...]] = CAMERA_NAMES
    default_camera: ClassVar[str] = "top"
    control_dt: ClassVar[float] = 0.02
    # Perturbation hooks (SUITE): where `layout` puts distractors, where `background` puts a wall.
    clutter_region: ClassVar[tuple[tuple[float, float], tuple[float, float]]] = ((-0.32, 0.32), (0.2, 0.8))
    backdrop: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]]] = ((0.0, 1.5, 0.3), (1.6, 0.02, 1.1))
    # -------------------------------------------------------------------- model and state
    elapsed_steps: int = 0
    """Control steps since the last reset (the scripted experts index their plans by it)."""
    episode_index: int = -1
    """Number of resets so far minus one; lets an expert notice a new episode."""

    # The constructor is MujocoTaskEnv's (obs_type, cameras, image_size, render_mode,
    # terminate_on_success, high_quality_render); it calls this first.
    def _build_model(self, high_quality_render: bool) -> mujoco.MjModel:
        model = build_scene(self._props(), high_quality_render, self.perturbation_mjcf())
        self.arms = tuple(ArmIndex.from_model(model, side) for side in SIDES)
        low = np.concatenate([np.r_[arm.joint_range[:, 0], 0.0] for arm in self.arms])
        high = np.concatenate([np.r_[arm.joint_range[:, 1], 1.0] for arm in self.arms])
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.table_geom = model.geom("table").id
        self._arm_actuators = np.concatenate([arm.arm_actuators for arm in self.arms])
        self._action_arm_slots = np.r_[0:6, 7:13]
        return model

    def _state_vector(self) -> np.ndarray:
        qpos, qvel = self.data.qpos, self.data.qvel
        positions, velocities = [], []
        for arm in self.arms:
            positions += [qpos[arm.qpos], [finger_to_gripper(qpos[arm.finger_qpos[0]])]]
            velocities += [qvel[arm.dof], [qvel[arm.finger_dof[0]] / FINGER_TRAVEL]]
        return np.concatenate(positions + velocities)

    def _reset_task(self) -> None:
        self.elapsed_steps = 0
        self.episode_index += 1
        for arm in self.arms:
            self.data.qpos[arm.qpos] = HOME_ARM_QPOS + self.robot_init_offset(len(HOME_ARM_QPOS))
            finger = gripper_to_finger(HOME_GRIPPER)
            self.data.qpos[list(arm.finger_qpos)] = (finger, -finger)
        self._apply_targets(np.tile(np.r_[HOME_ARM_QPOS, HOME_GRIPPER], 2))
        self._place_objects()

    def _apply_targets(self, action: np.ndarray) -> None:
        ctrl = self.data.ctrl
        ctrl[self._arm_actuators] = action[self._action_arm_slots]
        for arm, opening in zip(self.arms, (action[6], action[13])):
            finger = gripper_to_finger(opening)
            ctrl[arm.finger_actuators[0]] = finger
            ctrl[arm.finger_actuators[1]] = -finger

    def _apply_action(self, action: np.ndarray) -> None:
        self._apply_targets(action)
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        self.elapsed_steps += 1

    # ------------------------------------------------------------------- hooks for tasks
    def _props(self) -> str:
        """MJCF file in ``latent_gym/assets/aloha`` with the task's objects."""
        raise NotImplementedError

    def _place_objects(self) -> None:
        """Put the task's objects at poses drawn with ``self.np_random`` (arms already at rest)."""
        raise NotImplementedError

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None):
        """``experts.ExpertPlan`` for the scripted expert, from the current state at plan ``step``.

        ``step``: the expert's plan clock (the control step in the fast style; slower, fractional
        and paused in the human style); waypoint steps are on the same clock.
        ``commanded``: when re-asked mid-episode, the pinch positions the previous plan commands
        at this step, per side (they differ from the measured ones by the servos' lag and sag).
        """
        raise NotImplementedError

    def make_expert(self, noise: float = 0.0, seed: int | None = None, style: str = "human"):
        """Scripted expert: waypoints in end-effector space, IK to joint targets, Gaussian action noise.

        ``style``: ``"human"`` (minimum-jerk, slower, pauses at grasp and release, seeded timing
        variety) or ``"fast"`` (the plan at one plan step per control step, linear in between).
        """
        from latent_gym.envs.aloha.experts import WaypointExpert

        return WaypointExpert(self, noise=noise, seed=seed, style=style)

    # ------------------------------------------------------------------ helpers for tasks
    def gripper_opening(self, side: str) -> float:
        arm = self.arms[SIDES.index(side)]
        return float(finger_to_gripper(self.data.qpos[arm.finger_qpos[0]]))

    def pinch_position(self, side: str) -> np.ndarray:
        return self.data.site_xpos[self.arms[SIDES.index(side)].pinch_site].copy()

    def pinch_quat(self, side: str) -> tuple[float, float, float, float]:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self.arms[SIDES.index(side)].pinch_site])
        return tuple(float(v) for v in quat)
