"""Scripted experts for the Franka tasks: a task's waypoint plan, tracked in one of two styles.

An expert reads privileged simulator state (object poses) from the env it was made for. Each
task class has a plan, its method ``expert_plan(phase) -> Waypoint | None``, that gives the tool
target of a phase from the current state (``None`` once the plan is finished). The expert
advances to the next phase when the tool is within the waypoint's tolerance and has held it
``settle_steps``.

Two styles track the same plan:

- ``"fast"`` jumps the controller's goal straight at each waypoint, at the action limit (a pick
  takes about a dozen steps). Kept bit for bit as the original experts.
- ``"human"`` (the default) moves like a teleoperator: each phase is a minimum-jerk segment from
  where the goal is to the waypoint, at a peak speed of a few tenths of a metre per second in free
  space and about a tenth near contact, with a sideways bow through free space, short pauses when
  the gripper closes or opens and a beat of hesitation at the end of a segment. Speeds, bows and
  pauses are drawn per episode and per segment from the expert's seeded generator.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from latent_gym.config_checks import check_choice
from latent_gym.envs import EXPERT_STYLES
from latent_gym.envs.franka.controller import rotation_vector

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
    contact: bool = False
    """The motion to this waypoint makes or keeps contact (descending onto an object, pulling a
    handle, pushing): the human style moves slowly and straight there."""
    max_speed: float | None = None
    """Cap (m/s) on the commanded tool speed in both styles (a push at the action limit would kick
    the object away); None = no cap beyond the action limit."""


@dataclass(frozen=True)
class HumanMotionConfig:
    """How the ``"human"`` style paces the plan. Ranges are sampled uniformly per episode or segment."""

    free_speed: tuple[float, float] = (0.2, 0.3)
    """Peak tool speed (m/s) of free-space segments, drawn once per episode."""
    contact_speed: tuple[float, float] = (0.07, 0.1)
    """Peak tool speed (m/s) of segments that make or keep contact, drawn once per episode."""
    segment_speed_jitter: float = 0.15
    """Each segment's peak speed is the episode's times a factor in ``1 +- jitter``."""
    turn_speed: float = 1.2
    """Peak tool turning rate (rad/s); long yaw changes stretch a segment."""
    min_duration: float = 0.3
    """Shortest segment (s), also the length of a segment that only works the gripper."""
    gripper_pause_steps: tuple[int, int] = (3, 6)
    """Extra steps held still when the gripper closes or opens (inclusive range)."""
    end_pause_steps: tuple[int, int] = (0, 2)
    """Steps of hesitation at the end of every segment (inclusive range)."""
    max_bow: float = 0.04
    """Largest sideways/upward bow (m) midway along a free-space segment."""

    def __post_init__(self):
        for name in ("free_speed", "contact_speed"):
            low, high = getattr(self, name)
            if not (0 < low <= high):
                raise ValueError(f"{name} must be a (low, high) range of positive speeds, got {getattr(self, name)!r}")
        for name in ("gripper_pause_steps", "end_pause_steps"):
            low, high = getattr(self, name)
            if not (0 <= low <= high):
                raise ValueError(f"{name} must be a (low, high) range of step counts >= 0, got {getattr(self, name)!r}")
        if not (0 <= self.segment_speed_jitter < 1):
            raise ValueError(f"segment_speed_jitter must be in [0, 1), got {self.segment_speed_jitter!r}")
        for name in ("turn_speed", "min_duration"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not self.max_bow >= 0:
            raise ValueError(f"max_bow must be >= 0, got {self.max_bow!r}")


def minimum_jerk(progress: float) -> float:
    """Minimum-jerk blend 10t^3 - 15t^4 + 6t^5 for ``progress`` in [0, 1] (zero speed and acceleration at both ends)."""
    t = min(max(progress, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


MINIMUM_JERK_PEAK_SPEED = 1.875
"""Peak of d/dt minimum_jerk(t) over [0, 1]: a segment of length D and duration T peaks at 1.875 D / T."""


# ---------------------------------------------------------------------- plan helpers for tasks
def body_yaw(env: FrankaTaskEnv, body: str, symmetry: float = np.pi / 2) -> float:
    """Yaw of ``body`` about z, folded into [-symmetry/2, symmetry/2) (a cube looks the same every 90 deg)."""
    rotation = env.data.xmat[env.body_id(body)].reshape(3, 3)
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    return float((yaw + symmetry / 2) % symmetry - symmetry / 2)


def fold_yaw(yaw: float) -> float:
    """A tool yaw folded into [-pi/2, pi/2) (the two fingers are interchangeable)."""
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


def tool_position_and_yaw(env: FrankaTaskEnv) -> tuple[np.ndarray, float]:
    """The tool position and its yaw about z."""
    position, rotation = env.tool_pose()
    return position, float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def pick_phases(
    env: FrankaTaskEnv,
    body: str,
    phase: int,
    grasp_offset: float = GRASP_OFFSET,
    lift_height: float = CRUISE_HEIGHT,
    yaw_offset: float = 0.0,
) -> Waypoint | None:
    """Phases 0-3 of every pick of a cube-like ``body``: above, down, close, up to ``lift_height``.
    ``None`` past phase 3. ``yaw_offset``: added to the body's folded yaw (pi/2 grasps the other
    pair of faces).

    Once the fingers close, targets come from the tool's own pose, not the object's: the held
    object follows the tool, and chasing it would feed every slip back into the motion.
    """
    if phase <= 1:
        position, yaw = env.body_position(body), body_yaw(env, body)
        if yaw_offset:
            yaw = fold_yaw(yaw + yaw_offset)
        if phase == 0:
            return Waypoint(position + (0, 0, 0.08), yaw, OPEN, tolerance=0.015)
        return Waypoint(position + (0, 0, grasp_offset), yaw, OPEN, tolerance=0.006, contact=True)
    return close_and_lift(env, phase, body, lift_height)


def close_and_lift(
    env: FrankaTaskEnv, phase: int, body: str, lift_height: float = CRUISE_HEIGHT, max_speed: float | None = None
) -> Waypoint | None:
    """Phases 2-3 of a pick: close the gripper where the tool is, then lift to ``lift_height``
    (at most ``max_speed``, m/s)."""
    tool, yaw = tool_position_and_yaw(env)
    if phase == 2:
        return Waypoint(tool, yaw, CLOSED, tolerance=0.02, settle_steps=3)
    if phase == 3:
        lifted = np.array([*tool[:2], lift_height])
        return Waypoint(lifted, yaw, CLOSED, tolerance=0.02, holding=body, max_speed=max_speed)
    return None


def carry_and_release(
    env: FrankaTaskEnv,
    phase: int,
    body: str,
    target: np.ndarray,
    release_height: float,
    first_phase: int = 4,
    cruise_height: float = CRUISE_HEIGHT,
    yaw: float | None = None,
    max_speed: float | None = None,
) -> Waypoint | None:
    """Phases ``first_phase`` .. +3 after a pick: over ``target`` at ``cruise_height``, down to
    ``release_height``, open, back up. ``yaw``: turn the tool to it on the way (None: keep the
    current one); ``max_speed`` (m/s): cap on the carry with the object."""
    if yaw is None:
        _, yaw = tool_position_and_yaw(env)
    above = np.array([target[0], target[1], cruise_height])
    release = np.array([target[0], target[1], release_height])
    step = phase - first_phase
    if step == 0:
        return Waypoint(above, yaw, CLOSED, tolerance=0.01, holding=body, max_speed=max_speed)
    if step == 1:
        return Waypoint(release, yaw, CLOSED, tolerance=0.008, holding=body, contact=True, max_speed=max_speed)
    if step == 2:
        return Waypoint(release, yaw, OPEN, tolerance=0.02, settle_steps=3)
    if step == 3:
        return Waypoint(above, yaw, OPEN, tolerance=0.02)
    return None


# --------------------------------------------------------------------------------- the expert
@dataclass
class _Segment:
    """The human-style motion of one phase: a minimum-jerk blend from ``start`` to the waypoint."""

    phase: int
    start: np.ndarray
    start_rotation: np.ndarray
    steps: int
    """Control steps the blend takes."""
    bow: np.ndarray
    """Offset (m) added midway, faded in and out with the blend."""
    gripper_pause: int
    end_pause: int
    elapsed: int = 0


class WaypointExpert:
    """Follows ``env.expert_plan``; ``noise`` is the std of Gaussian noise on the normalized action.

    ``style``: ``"human"`` (minimum-jerk segments at teleoperation speeds) or ``"fast"`` (jump
    the goal at each waypoint at the action limit). ``seed``: the action noise and the human-style
    variety; ``None`` derives it from (a copy of) the env's generator, so the same env seed gives
    the same demonstration without consuming the env's own random stream.

    The same ``noise`` weighs more in the human style: its steps move the goal by 0.3-1.5 cm where
    fast steps move it 5 cm, and it spends ten times longer next to the objects. Measured on
    seeds 0-9: noise 0.05 keeps LiftCube and PlaceBlock at 100% (StackBowls 60%), noise 0.1 drops
    them to 60% and 20%. The human style's own per-seed variety already diversifies the data.
    """

    def __init__(
        self,
        env: FrankaTaskEnv,
        noise: float = 0.0,
        seed: int | None = None,
        style: str = "human",
        motion: HumanMotionConfig | None = None,
    ):
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a non-negative number, got {noise!r}")
        check_choice("style", style, EXPERT_STYLES)
        self.env, self.noise, self.style = env, float(noise), style
        self.motion = motion or HumanMotionConfig()
        if seed is None:
            seed = int(copy.deepcopy(env.np_random).integers(2**63))
        # Action noise jitters the tool by about noise * max_translation per axis each step;
        # widening the tolerances by that much keeps noisy experts from waiting forever.
        self._noise_slack = 2.0 * self.noise * env.controller.config.max_translation
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start the plan from its first phase (call after every env reset).

        ``seed`` reseeds the action noise and the human-style variety (two separate streams, so
        the noise of a seed is the same in both styles); ``None`` carries on with the current ones.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.style_rng = np.random.default_rng([seed, 1])
        self.phase, self._settled, self._lost_steps = 0, 0, 0
        self._segment: _Segment | None = None
        motion = self.motion
        self._free_speed = float(self.style_rng.uniform(*motion.free_speed))
        self._contact_speed = float(self.style_rng.uniform(*motion.contact_speed))

    # ------------------------------------------------------------------ plan progress
    def _should_restart(self, waypoint: Waypoint | None) -> bool:
        """Start over when a held object slipped away or the plan ended without success."""
        if waypoint is None:
            return not self.env.unwrapped._is_success()
        if waypoint.holding is None or self.env.grasping(waypoint.holding):
            self._lost_steps = 0
            return False
        self._lost_steps += 1
        return self._lost_steps >= 2  # contacts flicker for a step now and then

    def _restart(self) -> Waypoint | None:
        self.phase, self._settled, self._lost_steps, self._segment = 0, 0, 0, None
        return self.env.expert_plan(self.phase)

    def _reached(self, waypoint: Waypoint, target_rotation: np.ndarray) -> bool:
        position, rotation = self.env.tool_pose()
        if np.linalg.norm(waypoint.position - position) > waypoint.tolerance + self._noise_slack:
            return False
        return np.linalg.norm(rotation_vector(target_rotation @ rotation.T)) <= ROTATION_TOLERANCE + 5 * self._noise_slack

    def _current_waypoint(self) -> tuple[Waypoint, np.ndarray] | tuple[None, None]:
        """Fast style: the waypoint to track now and its tool rotation, advancing past those already reached."""
        waypoint = self.env.expert_plan(self.phase)
        if self._should_restart(waypoint):
            waypoint = self._restart()
        while waypoint is not None:
            target_rotation = _yaw_rotation(waypoint.yaw) @ DOWN
            if not self._reached(waypoint, target_rotation):
                return waypoint, target_rotation
            if self._settled < waypoint.settle_steps:
                self._settled += 1
                return waypoint, target_rotation
            self.phase, self._settled = self.phase + 1, 0
            waypoint = self.env.expert_plan(self.phase)
        return None, None

    # ------------------------------------------------------------------ human style
    def _start_segment(self, waypoint: Waypoint, target_rotation: np.ndarray) -> _Segment:
        """Plan the blend of the current phase from the controller's goal pose."""
        controller, motion, rng = self.env.controller, self.motion, self.style_rng
        start, start_rotation = controller.goal_position.copy(), controller.goal_rotation.copy()
        offset = waypoint.position - start
        distance = float(np.linalg.norm(offset))
        turn = float(np.linalg.norm(rotation_vector(target_rotation @ start_rotation.T)))
        speed = (self._contact_speed if waypoint.contact else self._free_speed) * rng.uniform(
            1 - motion.segment_speed_jitter, 1 + motion.segment_speed_jitter
        )
        duration = max(
            motion.min_duration, MINIMUM_JERK_PEAK_SPEED * distance / speed, MINIMUM_JERK_PEAK_SPEED * turn / motion.turn_speed
        )
        bow = np.zeros(3)
        if not waypoint.contact and distance > 0.05 and motion.max_bow > 0:
            # A random direction across the segment, turned to point upwards (hands arc over the
            # table rather than dip into it), scaled by up to max_bow but not past a third of its length.
            across = rng.normal(size=3)
            across -= across.dot(offset) / distance**2 * offset
            if across[2] < 0:
                across = -across
            size = np.linalg.norm(across)
            if size > 1e-9:
                bow = across / size * rng.uniform(0.0, min(motion.max_bow, distance / 3))
        gripper_pause = int(rng.integers(motion.gripper_pause_steps[0], motion.gripper_pause_steps[1] + 1))
        end_pause = int(rng.integers(motion.end_pause_steps[0], motion.end_pause_steps[1] + 1))
        steps = max(1, math.ceil(duration / self.env.control_dt))
        return _Segment(self.phase, start, start_rotation, steps, bow, gripper_pause, end_pause)

    def _human_waypoint(self) -> tuple[Waypoint, np.ndarray, _Segment] | tuple[None, None, None]:
        """Human style: the waypoint of the current phase, its rotation and its segment (one phase change per step)."""
        waypoint = self.env.expert_plan(self.phase)
        if self._should_restart(waypoint):
            waypoint = self._restart()
        if waypoint is None:
            return None, None, None
        target_rotation = _yaw_rotation(waypoint.yaw) @ DOWN
        segment = self._segment
        if segment is not None and segment.phase == self.phase and segment.elapsed >= segment.steps:
            hold = (waypoint.settle_steps + segment.gripper_pause if waypoint.settle_steps else 0) + segment.end_pause
            if self._reached(waypoint, target_rotation):
                if self._settled < hold:
                    self._settled += 1
                else:
                    self.phase, self._settled = self.phase + 1, 0
                    waypoint = self.env.expert_plan(self.phase)
                    if waypoint is None:
                        return None, None, None
                    target_rotation = _yaw_rotation(waypoint.yaw) @ DOWN
        if self._segment is None or self._segment.phase != self.phase:
            self._segment = self._start_segment(waypoint, target_rotation)
        return waypoint, target_rotation, self._segment

    def _human_reference(self, waypoint: Waypoint, target_rotation: np.ndarray, segment: _Segment):
        """The pose the blend is at after this step: (position, rotation)."""
        segment.elapsed += 1
        blend = minimum_jerk(segment.elapsed / segment.steps)
        # The target is read again every step (objects and handles move); the start stays put.
        position = segment.start + blend * (waypoint.position - segment.start) + 4 * blend * (1 - blend) * segment.bow
        turn = rotation_vector(target_rotation @ segment.start_rotation.T)
        rotation = _rotation_about(turn * blend) @ segment.start_rotation
        return position, rotation

    # ------------------------------------------------------------------ acting
    def __call__(self, obs=None) -> np.ndarray:
        if self.style == "human":
            waypoint, target_rotation, segment = self._human_waypoint()
            if waypoint is not None:
                position, rotation = self._human_reference(waypoint, target_rotation, segment)
        else:
            waypoint, target_rotation = self._current_waypoint()
            position, rotation = (None, None) if waypoint is None else (waypoint.position, target_rotation)
        config = self.env.controller.config
        action = np.zeros(7)
        if waypoint is None:  # plan finished: hold still with the last gripper command
            final = self.env.expert_plan(self.phase - 1) if self.phase > 0 else None
            action[6] = final.gripper if final is not None else OPEN
        else:
            # Steer the controller's goal pose, not the measured one: the goal already leads the
            # tool by the servo lag, and correcting the measured error again would oscillate.
            controller = self.env.controller
            action[:3] = (position - controller.goal_position) / config.max_translation
            if waypoint.max_speed is not None:
                speed = waypoint.max_speed
                if self.style == "human" and waypoint.contact:
                    speed = min(speed, self._contact_speed)
                limit = speed * self.env.control_dt / config.max_translation
                size = float(np.linalg.norm(action[:3]))
                if size > limit:
                    action[:3] *= limit / size
            action[3:6] = rotation_vector(rotation @ controller.goal_rotation.T) / config.max_rotation
            action[6] = waypoint.gripper
        if self.noise > 0:
            action = action + self.rng.normal(0.0, self.noise, size=7)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation_about(vector: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector (Rodrigues)."""
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.eye(3)
    x, y, z = vector / angle
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * skew + (1 - math.cos(angle)) * skew @ skew
