"""Differential-IK end-effector controller for the Panda.

One control step turns a normalized action [dx, dy, dz, droll, dpitch, dyaw, gripper] into
joint position targets: the Cartesian delta (in the robot base frame = world frame) is mapped to
joint increments with damped least squares on the tool-site Jacobian, a null-space term pulls
the arm toward its home posture, and the joint servos in the MJCF track the targets during the
physics substeps. The controller keeps a goal pose that each action moves by its delta; joint targets chase the
goal, so servo lag does not accumulate into drift and a zero action holds the pose. The goal may
lead the measured tool by at most ``max_goal_lead`` (no wind-up when the arm is blocked) and
stays inside ``workspace_low``/``workspace_high``. The links are gravity compensated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

try:
    # The LAPACK gufunc np.linalg.solve wraps; calling it directly skips ~10 Python-level checks per
    # step. Only used on the damped matrix J J^T + d^2 I, which is symmetric positive definite
    # (never singular), so np.linalg.solve's singular-matrix error handling is not needed.
    from numpy.linalg._umath_linalg import solve as _lapack_solve
except ImportError:  # pragma: no cover - other numpy layouts
    _lapack_solve = None

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
ARM_ACTUATORS = tuple(f"act_joint{i}" for i in range(1, 8))
FINGER_ACTUATORS = ("act_fingers",)
TOOL_SITE = "tcp"
FINGER_TRAVEL = 0.04
"""Opening of one finger in metres at gripper command -1 (fully open); +1 closes to 0."""


@dataclass(frozen=True)
class EndEffectorControlConfig:
    """Scaling and gains of the end-effector delta controller."""

    max_translation: float = 0.05
    """Metres of tool motion commanded by an action component of +-1 (robosuite OSC_POSE's limit)."""
    max_rotation: float = 0.5
    """Radians of tool rotation commanded by a rotation component of +-1 (axis-angle, base frame)."""
    damping: float = 0.05
    """Damped-least-squares factor; keeps joint increments bounded near singular poses."""
    posture_gain: float = 0.1
    """Fraction of the gap to the home posture closed per step in the Jacobian's null space."""
    max_goal_lead: float = 0.05
    """Metres the goal position may lead the measured tool position."""
    max_goal_lead_rotation: float = 0.5
    """Radians the goal orientation may lead the measured tool orientation."""
    binary_gripper: bool = False
    """Close fully for a gripper command above 0 and open fully otherwise (the -1/+1 gripper of
    LIBERO and robomimic demonstrations), instead of a finger position in proportion to it."""
    workspace_low: tuple[float, float, float] = (0.15, -0.5, 0.02)
    """Lower corner (m, base frame) of the box the goal tool position is kept in."""
    workspace_high: tuple[float, float, float] = (0.85, 0.5, 0.6)
    """Upper corner (m, base frame) of that box."""

    def __post_init__(self):
        if not np.all(np.less(self.workspace_low, self.workspace_high)) or len(self.workspace_low) != 3:
            raise ValueError(
                f"workspace_low {self.workspace_low!r} must be 3 values below workspace_high {self.workspace_high!r}"
            )
        for name in ("max_translation", "max_rotation", "damping", "max_goal_lead", "max_goal_lead_rotation"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 0 <= self.posture_gain <= 1:
            raise ValueError(f"posture_gain must be in [0, 1], got {self.posture_gain!r}")


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a 3x3 rotation matrix."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    vector = np.empty(3)
    mujoco.mju_quat2Vel(vector, quat, 1.0)
    return vector


def contiguous_index(indices: np.ndarray) -> slice | np.ndarray:
    """A slice when ``indices`` are consecutive (a view instead of a fancy-indexed copy per step)."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


class DifferentialIKController:
    """Maps normalized end-effector deltas to joint position targets of the Panda."""

    def __init__(self, model: mujoco.MjModel, home_qpos: np.ndarray, config: EndEffectorControlConfig | None = None):
        self.model = model
        self.config = config or EndEffectorControlConfig()
        self.site_id = model.site(TOOL_SITE).id
        joints = [model.joint(name) for name in ARM_JOINTS]
        self.qpos_index = np.array([j.qposadr[0] for j in joints])
        self.dof_index = np.array([j.dofadr[0] for j in joints])
        self.joint_low = np.array([j.range[0] for j in joints])
        self.joint_high = np.array([j.range[1] for j in joints])
        self.arm_actuators = np.array([model.actuator(name).id for name in ARM_ACTUATORS])
        self.finger_actuators = np.array([model.actuator(name).id for name in FINGER_ACTUATORS])
        self.home_qpos = np.asarray(home_qpos, dtype=np.float64)
        self._damping_matrix = (self.config.damping**2) * np.eye(6)
        self._identity = np.eye(len(joints))
        self.goal_position = np.zeros(3)
        self.goal_rotation = np.eye(3)
        # Per-step work of apply()/joint_increment() is a few dozen tiny numpy ops, so their
        # Python overhead matters: precompute indices, bounds and scratch buffers once.
        self.qpos_slice = contiguous_index(self.qpos_index)
        self._arm_ctrl = contiguous_index(self.arm_actuators)
        self._finger_ctrl = contiguous_index(self.finger_actuators)
        self._jacobian = np.zeros((6, model.nv))  # [position rows; rotation rows], filled in place
        self._jacobian_rows = (self._jacobian[:3], self._jacobian[3:])
        self._arm_jacobian = np.empty((6, len(joints)))
        self._workspace_low = np.array(self.config.workspace_low, dtype=np.float64)
        self._workspace_high = np.array(self.config.workspace_high, dtype=np.float64)
        self._error = np.empty(6)
        self._quat = np.empty(4)

    def tool_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(position, 3x3 rotation) of the tool site in the base frame."""
        return data.site_xpos[self.site_id].copy(), data.site_xmat[self.site_id].reshape(3, 3).copy()

    def joint_increment(self, data: mujoco.MjData, twist: np.ndarray) -> np.ndarray:
        """Joint increments realising the 6-vector ``twist`` = [translation (m), rotation vector (rad)]."""
        mujoco.mj_jacSite(self.model, data, *self._jacobian_rows, self.site_id)
        jacobian = self._jacobian.take(self.dof_index, axis=1, out=self._arm_jacobian)
        damped = jacobian @ jacobian.T + self._damping_matrix
        if _lapack_solve is not None:
            solved = _lapack_solve(damped, jacobian, signature="dd->d")
        else:
            solved = np.linalg.solve(damped, jacobian)
        pseudo_inverse = solved.T  # J^T (J J^T + d^2 I)^-1; damped is symmetric
        increment = pseudo_inverse @ twist
        q = data.qpos[self.qpos_slice]
        null_space = self._identity - pseudo_inverse @ jacobian
        return increment + null_space @ (self.config.posture_gain * (self.home_qpos - q))

    def apply(self, data: mujoco.MjData, action: np.ndarray) -> None:
        """Move the goal by a normalized, validated 7-vector action and write actuator targets."""
        config = self.config
        # Views, not copies: nothing below changes the pose before it is last read.
        position = data.site_xpos[self.site_id]
        rotation = data.site_xmat[self.site_id].reshape(3, 3)
        # np.minimum/np.maximum == np.clip here (finite values, low <= high), minus its Python-level dispatch.
        goal = self.goal_position + action[:3] * config.max_translation
        goal = np.minimum(np.maximum(goal, position - config.max_goal_lead), position + config.max_goal_lead)
        self.goal_position = np.minimum(np.maximum(goal, self._workspace_low), self._workspace_high)
        goal_rotation = _rotation_from_vector(action[3:6] * config.max_rotation) @ self.goal_rotation
        error = self._error
        np.subtract(self.goal_position, position, out=error[:3])
        # The rotation error is the goal's lead over the tool: computed once, and again only if
        # the goal had to be pulled back.
        lead = self._rotation_vector(goal_rotation @ rotation.T, error[3:])
        lead_angle = norm(lead)
        if lead_angle > config.max_goal_lead_rotation:
            goal_rotation = _rotation_from_vector(lead * (config.max_goal_lead_rotation / lead_angle)) @ rotation
            self._rotation_vector(goal_rotation @ rotation.T, error[3:])
        self.goal_rotation = goal_rotation
        q = data.qpos[self.qpos_slice]
        data.ctrl[self._arm_ctrl] = np.minimum(np.maximum(q + self.joint_increment(data, error), self.joint_low), self.joint_high)
        gripper = (1.0 if action[6] > 0 else -1.0) if config.binary_gripper else action[6]
        data.ctrl[self._finger_ctrl] = gripper_to_finger_position(gripper)

    def _rotation_vector(self, rotation: np.ndarray, out: np.ndarray) -> np.ndarray:
        """rotation_vector() of a fresh (C-contiguous float64) matrix product, into ``out``."""
        mujoco.mju_mat2Quat(self._quat, rotation.ravel())
        mujoco.mju_quat2Vel(out, self._quat, 1.0)
        return out

    def reset(self, data: mujoco.MjData, gripper: float = -1.0) -> None:
        """Take the current tool pose as the goal and hold it (call after every env reset)."""
        self.goal_position, self.goal_rotation = self.tool_pose(data)
        data.ctrl[self.arm_actuators] = data.qpos[self.qpos_index]
        data.ctrl[self.finger_actuators] = gripper_to_finger_position(gripper)


def norm(vector: np.ndarray) -> float:
    """Euclidean norm of a 1-D float vector: np.linalg.norm's own sqrt(x . x), without its
    dispatch overhead (the controller and the rewards call this every step)."""
    return math.sqrt(vector.dot(vector))


def _quat_from_rotation_vector(vector: np.ndarray) -> np.ndarray:
    angle = norm(vector)
    if angle <= 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    # mju_axisAngle2Quat(axis = vector / angle, angle) spelled out in floats (same operations,
    # same libm sin/cos, bit-identical results): saves several numpy/binding calls per step.
    half = angle * 0.5
    sine = math.sin(half)
    x, y, z = vector.tolist()
    return np.array([math.cos(half), x / angle * sine, y / angle * sine, z / angle * sine])


def _rotation_from_vector(vector: np.ndarray) -> np.ndarray:
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, _quat_from_rotation_vector(vector))
    return matrix.reshape(3, 3)


def gripper_to_finger_position(command: float) -> float:
    """Finger joint target for a gripper command in [-1 (open), +1 (closed)]."""
    return FINGER_TRAVEL * (1.0 - float(command)) / 2.0


def solve_home_qpos(model: mujoco.MjModel, position, rotation, initial_qpos, iterations: int = 300) -> np.ndarray:
    """Joint angles that put the tool at ``position``/``rotation`` (offline helper used to pick home poses)."""
    data = mujoco.MjData(model)
    controller = DifferentialIKController(model, np.asarray(initial_qpos, float), EndEffectorControlConfig(posture_gain=0.0))
    data.qpos[controller.qpos_index] = initial_qpos
    for _ in range(iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        tool_position, tool_rotation = controller.tool_pose(data)
        error = np.concatenate([np.asarray(position) - tool_position, rotation_vector(np.asarray(rotation) @ tool_rotation.T)])
        data.qpos[controller.qpos_index] = np.clip(
            data.qpos[controller.qpos_index] + controller.joint_increment(data, error),
            controller.joint_low,
            controller.joint_high,
        )
    return data.qpos[controller.qpos_index].copy()
