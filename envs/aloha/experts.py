"""Scripted ALOHA experts: end-effector waypoints turned into joint targets by inverse kinematics.

A task describes an episode as a list of :class:`Waypoint` per arm (pinch-site pose and gripper
opening at given control steps), computed from the privileged object poses. The expert
interpolates the poses step by step (linear in position, spherical in orientation) and solves
IK for each step's pose. A task may ask to be asked again at later steps
(``ExpertPlan.replan_at``), e.g. to aim a hand-over at where the object really is.

Two styles follow the same waypoints. ``"fast"`` walks the plan one plan step per control step
and interpolates the pose linearly (the original experts). ``"human"`` moves the way an ALOHA
teleoperator does, who drives the joints through a leader arm: IK only at the waypoints
(keyframes), minimum-jerk interpolation of the joint angles between them (each keyframe is
approached and left at rest), the plan clock slowed by a per-episode factor, a short pause
after every grasp and release, and a bend in the first (free-space) approach; the factor, the
pause lengths and the bend are drawn per episode from the expert's seeded generator. Joint-space keyframes also avoid the fast style's occasional
wrist spin: where the forearm roll and the wrist rotation are redundant, per-step IK can swap
between their two splits from one step to the next (a jump of up to 2.5 rad of both joints).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from latent_gym.config_checks import check_choice
from latent_gym.envs import EXPERT_STYLES
from latent_gym.envs.aloha.ik import ArmIK

if TYPE_CHECKING:
    from latent_gym.envs.aloha.base import AlohaTaskEnv


@dataclass(frozen=True)
class Waypoint:
    """Pose of one arm's pinch site, reached at a given control step."""

    step: int
    """Control step (0 = first step of the episode) at which the pose is reached."""
    position: tuple[float, float, float]
    """World position of the point between the finger pads, metres."""
    quat: tuple[float, float, float, float]
    """World orientation of the gripper frame (w, x, y, z): x out of the gripper, y along the fingers' travel."""
    gripper: float
    """Gripper opening, 0 closed .. 1 open."""


@dataclass(frozen=True)
class ExpertPlan:
    """What a task's ``expert_plan()`` returns."""

    left: list[Waypoint]
    """Waypoints of the left arm, in increasing step order."""
    right: list[Waypoint]
    """Waypoints of the right arm, in increasing step order."""
    replan_at: tuple[int, ...] = ()
    """Later plan steps at which to call ``expert_plan()`` again; the new plan replaces the old from then on."""

    def grip_steps(self) -> set[float]:
        """Plan steps at which a gripper finishes closing or opening (where the human style pauses)."""
        return {
            after.step
            for path in (self.left, self.right)
            for before, after in zip(path, path[1:])
            if before.gripper != after.gripper
        }


@dataclass(frozen=True)
class HumanPacing:
    """How the ``"human"`` style paces a plan; each episode draws its own values from these."""

    slowdown: tuple[float, float] = (1.25, 1.6)
    """Control steps per plan step (the fast style takes 1)."""
    pause_steps: tuple[int, int] = (4, 12)
    """Control steps the plan clock stands still after each grasp or release, inclusive."""
    approach_spread: float = 0.05
    """Standard deviation (rad) of a per-episode offset of the waist, shoulder and elbow halfway
    along each arm's first segment (from rest towards the object: free space in every task), so
    that the approach path differs from episode to episode."""


def gripper_quat(pointing: np.ndarray, finger_axis: np.ndarray) -> tuple[float, float, float, float]:
    """Orientation whose x axis is ``pointing`` and whose y axis is ``finger_axis`` (orthogonalized)."""
    x_axis = np.asarray(pointing, dtype=np.float64)
    x_axis = x_axis / np.linalg.norm(x_axis)
    y_axis = np.asarray(finger_axis, dtype=np.float64)
    y_axis = y_axis - x_axis * (x_axis @ y_axis)
    y_axis = y_axis / np.linalg.norm(y_axis)
    rotation = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    return tuple(float(v) for v in quat)


def _slerp(q0: np.ndarray, q1: np.ndarray, fraction: float) -> np.ndarray:
    if q0 @ q1 < 0:
        q1 = -q1
    cos_angle = min(1.0, float(q0 @ q1))
    angle = np.arccos(cos_angle)
    if angle < 1e-6:
        return q0
    return (np.sin((1 - fraction) * angle) * q0 + np.sin(fraction * angle) * q1) / np.sin(angle)


def minimum_jerk(fraction: float) -> float:
    """Progress along a segment at time ``fraction`` (both 0..1) with zero speed and acceleration at its ends."""
    return fraction**3 * (10.0 - 15.0 * fraction + 6.0 * fraction**2)


def interpolate(waypoints: list[Waypoint], step: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(position, quat, gripper) at plan ``step``, linear between waypoints (the fast style); holds the
    last waypoint after it."""
    if step <= waypoints[0].step:
        first = waypoints[0]
        return np.array(first.position), np.array(first.quat), first.gripper
    for before, after in zip(waypoints, waypoints[1:]):
        if step <= after.step:
            fraction = (step - before.step) / max(1, after.step - before.step)
            position = (1 - fraction) * np.array(before.position) + fraction * np.array(after.position)
            quat = _slerp(np.array(before.quat), np.array(after.quat), fraction)
            gripper = (1 - fraction) * before.gripper + fraction * after.gripper
            return position, quat, gripper
    last = waypoints[-1]
    return np.array(last.position), np.array(last.quat), last.gripper


class PlanClock:
    """Maps control steps to plan steps: one to one in the fast style, slowed and paused in the human one.

    The clock only moves forward, one control step at a time, so a plan replaced mid-episode
    continues from the same plan step.
    """

    def __init__(self, style: str, pacing: HumanPacing, rng: np.random.Generator | None):
        self.human = style == "human"
        self.pacing = pacing
        self.plan_step = 0.0
        self.control_step = 0
        self._pause_left = 0
        self._rng = rng
        self.rate = 1.0 if rng is None else 1.0 / rng.uniform(*pacing.slowdown)

    def advance_to(self, control_step: int, grip_steps: set[float]) -> float:
        """Plan step at ``control_step`` (not before the last one asked); pauses at ``grip_steps``."""
        if not self.human:
            self.plan_step = float(control_step)
        while self.human and self.control_step < control_step:
            self.control_step += 1
            if self._pause_left > 0:
                self._pause_left -= 1
                continue
            start, end = self.plan_step, self.plan_step + self.rate
            reached = [grip for grip in grip_steps if start < grip <= end]
            if reached:
                # Stop exactly where the fingers finish moving, and wait there a little.
                end = min(reached)
                low, high = self.pacing.pause_steps
                self._pause_left = int(self._rng.integers(low, high + 1))
            self.plan_step = end
        self.control_step = control_step
        return self.plan_step


class WaypointExpert:
    """Scripted policy for an :class:`AlohaTaskEnv`; ``__call__(obs) -> 14-D action``.

    The waypoints are asked for at the first call of each episode (they read the object poses
    the env drew at reset) and again at the plan steps the task names, so ``reset()`` is only
    needed to reseed. Each call solves IK for the current step only, warm-started from the
    previous step's joints, so asking for new waypoints costs nothing.

    Seeding: ``seed`` (or ``reset(seed=...)``) seeds the action noise and, on a separate stream,
    the human style's per-episode pacing. Without a seed the pacing is drawn from a copy of the
    env's ``np_random`` at the episode's first call, so the same env seed gives the same
    demonstration and the env's own stream is left untouched.
    """

    def __init__(
        self,
        env: AlohaTaskEnv,
        noise: float = 0.0,
        seed: int | None = None,
        style: str = "human",
        pacing: HumanPacing | None = None,
    ):
        if not noise >= 0:
            raise ValueError(f"noise must be a non-negative number, got {noise!r}")
        check_choice("style", style, EXPERT_STYLES)
        self.env = env
        self.noise = float(noise)
        self.style = style
        self.pacing = pacing or HumanPacing()
        self._rng = np.random.default_rng(seed)
        self._pacing_rng = None if seed is None else self._pacing_stream(seed)
        self._solvers = {arm.side: ArmIK(env.model, arm) for arm in env.arms}
        self._plan: ExpertPlan | None = None
        self._planned_episode = -1
        self._clock: PlanClock | None = None
        self._joints: dict[str, np.ndarray] = {}
        self._keyframes: dict[str, list[np.ndarray]] = {}
        self._approach: dict[str, np.ndarray] = {}
        self._last: tuple[int, np.ndarray] | None = None

    @staticmethod
    def _pacing_stream(seed: int) -> np.random.Generator:
        # A stream of its own: the action noise draws stay what they were before styles existed.
        return np.random.default_rng([int(seed), 1])

    def reset(self, seed: int | None = None) -> None:
        """Forget the current plan; reseed the action noise and the pacing when ``seed`` is given."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._pacing_rng = self._pacing_stream(seed)
        self._plan = None

    def _new_clock(self) -> PlanClock:
        """The episode's plan clock; in the human style also draws the episode's approach offsets."""
        if self.style == "fast":
            return PlanClock("fast", self.pacing, None)
        rng = self._pacing_rng
        if rng is None:
            rng = np.random.default_rng(int(copy.deepcopy(self.env.np_random).integers(2**63)))
        clock = PlanClock("human", self.pacing, rng)
        self._approach = {side: rng.normal(0.0, self.pacing.approach_spread, 3) for side in ("left", "right")}
        return clock

    def _targets(self, step: int) -> np.ndarray:
        env = self.env
        new_episode = self._plan is None or self._planned_episode != env.episode_index
        if new_episode:
            self._planned_episode = env.episode_index
            for arm in env.arms:
                self._joints[arm.side] = env.data.qpos[arm.qpos].copy()
                self._solvers[arm.side].data.qpos[:] = env.data.qpos
            self._last = None
            self._clock = self._new_clock()
            self._clock.control_step = step
        if self._last is not None and self._last[0] == step:
            return self._last[1]
        plan_step = self._clock.advance_to(step, set() if new_episode else self._plan.grip_steps())
        if new_episode or (self._plan.replan_at and plan_step >= self._plan.replan_at[0]):
            # Tell the task where the old plan has the pinch points now (it may correct from there).
            commanded = None if new_episode else self._commanded_pinches(plan_step)
            plan = env.expert_plan(plan_step, commanded)
            self._plan = ExpertPlan(plan.left, plan.right, tuple(s for s in plan.replan_at if s > plan_step))
            if self.style == "human":
                self._keyframes = {side: self._solve_keyframes(side, path) for side, path in self._paths()}
                if not new_episode:
                    self._approach = {}  # a later plan's first segment may end at contact
        targets = np.zeros(14)
        for (side, path), offset in zip(self._paths(), (0, 7)):
            if self.style == "human":
                joints, gripper = self._interpolate_joints(side, path, plan_step)
            else:
                position, quat, gripper = interpolate(path, plan_step)
                first = step == 0 or new_episode
                joints, _ = self._solvers[side].solve(position, quat, self._joints[side], max_iterations=100 if first else 30)
            self._joints[side] = joints
            targets[offset : offset + 6] = joints
            targets[offset + 6] = gripper
        self._last = (step, targets)
        return targets

    def _paths(self) -> tuple[tuple[str, list[Waypoint]], tuple[str, list[Waypoint]]]:
        return ("left", self._plan.left), ("right", self._plan.right)

    def _solve_keyframes(self, side: str, path: list[Waypoint]) -> list[np.ndarray]:
        """Joint angles at each waypoint, each solve warm-started from the one before."""
        joints, keyframes = self._joints[side], []
        for waypoint in path:
            joints, _ = self._solvers[side].solve(
                np.array(waypoint.position), np.array(waypoint.quat), joints, max_iterations=100
            )
            keyframes.append(joints)
        return keyframes

    def _interpolate_joints(self, side: str, path: list[Waypoint], plan_step: float) -> tuple[np.ndarray, float]:
        """Human style: minimum-jerk between the keyframes around ``plan_step`` (held outside them)."""
        keyframes = self._keyframes[side]
        if plan_step <= path[0].step:
            return keyframes[0], path[0].gripper
        for index in range(1, len(path)):
            before, after = path[index - 1], path[index]
            if plan_step <= after.step:
                fraction = (plan_step - before.step) / max(1, after.step - before.step)
                progress = minimum_jerk(fraction)
                joints = keyframes[index - 1] + progress * (keyframes[index] - keyframes[index - 1])
                if index == 1 and side in self._approach:
                    # A bump that peaks halfway and starts and ends at rest: the path bends, its ends stay.
                    joints = joints.copy()
                    joints[:3] += self._approach[side] * (4.0 * fraction * (1.0 - fraction)) ** 2
                return joints, before.gripper + progress * (after.gripper - before.gripper)
        return keyframes[-1], path[-1].gripper

    def _commanded_pinches(self, plan_step: float) -> dict[str, np.ndarray]:
        """Where the current plan puts each pinch point at ``plan_step``."""
        if self.style == "fast":
            return {side: interpolate(path, plan_step)[0] for side, path in self._paths()}
        pinches = {}
        for side, path in self._paths():
            # Forward kinematics of the commanded joints, on the solver's private data.
            solver = self._solvers[side]
            solver.data.qpos[solver.arm.qpos] = self._interpolate_joints(side, path, plan_step)[0]
            mujoco.mj_kinematics(self.env.model, solver.data)
            pinches[side] = solver.data.site_xpos[solver.arm.pinch_site].copy()
        return pinches

    def __call__(self, obs=None) -> np.ndarray:
        env = self.env
        action = self._targets(env.elapsed_steps).copy()
        space = env.action_space
        if self.noise > 0:
            action += self._rng.normal(0.0, self.noise, 14) * (space.high - space.low) / 2
        return np.clip(action, space.low, space.high).astype(np.float32)
