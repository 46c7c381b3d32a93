"""Scripted experts for the Franka tasks: waypoint sequences tracked with a proportional servo.

An expert reads privileged simulator state (object poses) from the env it was made for. Each
task has a plan: a function ``(env, phase) -> Waypoint | None`` that gives the tool target of a
phase from the current state (``None`` once the plan is finished). The expert advances to the
next phase when the tool is within the waypoint's tolerance and has held it ``settle_steps``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from latent_gym.envs.franka.controller import rotation_vector
from latent_gym.envs.franka.pick_place import CUBE_HALF

if TYPE_CHECKING:
    from latent_gym.envs.franka.base import FrankaTaskEnv

OPEN, CLOSED = -1.0, 1.0
# Tool pointing down with the fingers closing along the base y axis (the home orientation).
DOWN = np.diag([1.0, -1.0, -1.0])
GRASP_OFFSET = 0.005
"""Tool height above a cube's centre when grasping (keeps the finger tips off the table)."""
CRUISE_HEIGHT = 0.16
ROTATION_TOLERANCE = 0.1
"""Orientation error (rad) under which a waypoint counts as reached."""


@dataclass(frozen=True)
class Waypoint:
    """A tool target: position (m, base frame), yaw about z (rad) and gripper command."""

    position: np.ndarray
    yaw: float
    gripper: float
    tolerance: float = 0.01
    """Position error (m) under which the waypoint counts as reached."""
    settle_steps: int = 0
    """Steps to keep commanding the waypoint once reached (lets the gripper close or open)."""
    holding: str | None = None
    """Body that must stay grasped during this phase; losing it restarts the plan."""


Plan = Callable[["FrankaTaskEnv", int], "Waypoint | None"]


def body_yaw(env: FrankaTaskEnv, body: str, symmetry: float = np.pi / 2) -> float:
    """Yaw of ``body`` about z, folded into [-symmetry/2, symmetry/2) (a cube looks the same every 90 deg)."""
    rotation = env.data.xmat[env.body_id(body)].reshape(3, 3)
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    return float((yaw + symmetry / 2) % symmetry - symmetry / 2)


def _pick_phases(env: FrankaTaskEnv, body: str, phase: int) -> Waypoint | None:
    """Phases 0-3 of every pick: above, down, close, up. ``None`` past phase 3.

    Once the fingers close, targets come from the tool's own pose, not the object's: the held
    object follows the tool, and chasing it would feed every slip back into the motion.
    """
    if phase <= 1:
        position, yaw = env.body_position(body), body_yaw(env, body)
        if phase == 0:
            return Waypoint(position + (0, 0, 0.08), yaw, OPEN, tolerance=0.015)
        return Waypoint(position + (0, 0, GRASP_OFFSET), yaw, OPEN, tolerance=0.006)
    tool, yaw = _tool_position_and_yaw(env)
    if phase == 2:
        return Waypoint(tool, yaw, CLOSED, tolerance=0.02, settle_steps=3)
    if phase == 3:
        return Waypoint(np.array([*tool[:2], CRUISE_HEIGHT]), yaw, CLOSED, tolerance=0.02, holding=body)
    return None


def _tool_position_and_yaw(env: FrankaTaskEnv) -> tuple[np.ndarray, float]:
    position, rotation = env.tool_pose()
    return position, float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def _carry_and_release(
    env: FrankaTaskEnv, phase: int, body: str, target: np.ndarray, release_height: float
) -> Waypoint | None:
    """Phases 4-7 after a pick: over ``target``, down to ``release_height``, open, back up."""
    _, yaw = _tool_position_and_yaw(env)
    above = np.array([target[0], target[1], CRUISE_HEIGHT])
    release = np.array([target[0], target[1], release_height])
    if phase == 4:
        return Waypoint(above, yaw, CLOSED, tolerance=0.01, holding=body)
    if phase == 5:
        return Waypoint(release, yaw, CLOSED, tolerance=0.008, holding=body)
    if phase == 6:
        return Waypoint(release, yaw, OPEN, tolerance=0.02, settle_steps=3)
    if phase == 7:
        return Waypoint(above, yaw, OPEN, tolerance=0.02)
    return None


def lift_cube_plan(env: FrankaTaskEnv, phase: int) -> Waypoint | None:
    return _pick_phases(env, "cube", phase)


def place_block_plan(env: FrankaTaskEnv, phase: int) -> Waypoint | None:
    if phase <= 3:
        return _pick_phases(env, "block", phase)
    return _carry_and_release(env, phase, "block", env.body_position("bowl"), release_height=0.075)


def stack_blocks_plan(env: FrankaTaskEnv, phase: int) -> Waypoint | None:
    if phase <= 3:
        return _pick_phases(env, "block", phase)
    base = env.body_position("base_block")
    # Release with the held block's bottom just above the base block's top face.
    release_height = base[2] + 1.25 * CUBE_HALF + CUBE_HALF + GRASP_OFFSET + 0.008
    return _carry_and_release(env, phase, "block", base, release_height)


def open_drawer_plan(env: FrankaTaskEnv, phase: int) -> Waypoint | None:
    """Pinch the handle bar from above and pull it along the drawer's slide direction."""
    pull = env.pull_direction()
    across = float(np.arctan2(pull[1], pull[0])) + np.pi / 2  # fingers close along the pull direction
    across = (across + np.pi / 2) % np.pi - np.pi / 2
    if phase <= 1:
        # Offset along the pull so the rear finger clears the drawer face.
        handle = env.handle_position() + 0.006 * pull
        if phase == 0:
            return Waypoint(handle + (0, 0, 0.08), across, OPEN, tolerance=0.012)
        return Waypoint(handle, across, OPEN, tolerance=0.006)
    if phase == 2:
        return Waypoint(env.tool_pose()[0], across, CLOSED, tolerance=0.02, settle_steps=3)
    if phase == 3:  # a fixed target past the goal opening (the handle itself moves with the drawer)
        return Waypoint(env.closed_handle_position() + 0.14 * pull, across, CLOSED, tolerance=0.01)
    return None


def close_drawer_plan(env: FrankaTaskEnv, phase: int) -> Waypoint | None:
    """Lower the closed gripper in front of the handle bar and push the drawer shut."""
    pull = env.pull_direction()
    clearance = 0.03 * pull  # bar radius + finger half thickness + margin
    if phase <= 1:
        in_front = env.handle_position() + clearance
        if phase == 0:
            return Waypoint(in_front + (0, 0, 0.08), 0.0, CLOSED, tolerance=0.015)
        return Waypoint(in_front, 0.0, CLOSED, tolerance=0.008)
    if phase == 2:  # aim a little past the closed position so the push ends against the stop
        return Waypoint(env.closed_handle_position() + clearance - 0.015 * pull, 0.0, CLOSED, tolerance=0.01)
    return None


PLANS: dict[str, Plan] = {
    "FrankaLiftCube": lift_cube_plan,
    "FrankaPlaceBlock": place_block_plan,
    "FrankaStackBlocks": stack_blocks_plan,
    "FrankaOpenDrawer": open_drawer_plan,
    "FrankaCloseDrawer": close_drawer_plan,
}


class WaypointExpert:
    """Follows a task plan; ``noise`` is the std of Gaussian noise on the normalized action."""

    def __init__(self, env: FrankaTaskEnv, plan: Plan, noise: float = 0.0, seed: int | None = None):
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a non-negative number, got {noise!r}")
        self.env, self.plan, self.noise = env, plan, float(noise)
        if seed is None:
            # Derive the noise seed from (a copy of) the env's generator: reproducible after a
            # seeded env reset, without consuming the env's own random stream.
            seed = int(copy.deepcopy(env.np_random).integers(2**63))
        self.rng = np.random.default_rng(seed)
        # Action noise jitters the tool by about noise * max_translation per axis each step;
        # widening the tolerances by that much keeps noisy experts from waiting forever.
        self._noise_slack = 2.0 * self.noise * env.controller.config.max_translation
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Start the plan from its first phase (call after every env reset); ``seed`` reseeds the noise."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.phase, self._settled, self._lost_steps = 0, 0, 0

    def _should_restart(self, waypoint: Waypoint | None) -> bool:
        """Start over when a held object slipped away or the plan ended without success."""
        if waypoint is None:
            return not self.env.unwrapped._is_success()
        if waypoint.holding is None or self.env.grasping(waypoint.holding):
            self._lost_steps = 0
            return False
        self._lost_steps += 1
        return self._lost_steps >= 2  # contacts flicker for a step now and then

    def _current_waypoint(self) -> tuple[Waypoint, np.ndarray] | tuple[None, None]:
        """The waypoint to track now and its tool rotation, advancing past those already reached."""
        waypoint = self.plan(self.env, self.phase)
        if self._should_restart(waypoint):
            self.phase, self._settled, self._lost_steps = 0, 0, 0
            waypoint = self.plan(self.env, self.phase)
        while waypoint is not None:
            position, rotation = self.env.tool_pose()
            target_rotation = _yaw_rotation(waypoint.yaw) @ DOWN
            if np.linalg.norm(waypoint.position - position) > waypoint.tolerance + self._noise_slack:
                return waypoint, target_rotation
            if np.linalg.norm(rotation_vector(target_rotation @ rotation.T)) > ROTATION_TOLERANCE + 5 * self._noise_slack:
                return waypoint, target_rotation
            if self._settled < waypoint.settle_steps:
                self._settled += 1
                return waypoint, target_rotation
            self.phase, self._settled = self.phase + 1, 0
            waypoint = self.plan(self.env, self.phase)
        return None, None

    def __call__(self, obs=None) -> np.ndarray:
        waypoint, target_rotation = self._current_waypoint()
        config = self.env.controller.config
        action = np.zeros(7)
        if waypoint is None:  # plan finished: hold still with the last gripper command
            final = self.plan(self.env, self.phase - 1) if self.phase > 0 else None
            action[6] = final.gripper if final is not None else OPEN
        else:
            # Steer the controller's goal pose, not the measured one: the goal already leads the
            # tool by the servo lag, and correcting the measured error again would oscillate.
            controller = self.env.controller
            action[:3] = (waypoint.position - controller.goal_position) / config.max_translation
            action[3:6] = rotation_vector(target_rotation @ controller.goal_rotation.T) / config.max_rotation
            action[6] = waypoint.gripper
        if self.noise > 0:
            action = action + self.rng.normal(0.0, self.noise, size=7)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_franka_expert(env: FrankaTaskEnv, noise: float = 0.0, seed: int | None = None) -> WaypointExpert:
    """The scripted expert of ``env``'s task."""
    plan = PLANS.get(type(env).__name__)
    if plan is None:
        raise TypeError(f"no scripted expert for {type(env).__name__}; known tasks: {sorted(PLANS)}")
    return WaypointExpert(env, plan, noise=noise, seed=seed)
