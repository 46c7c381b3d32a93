"""The Franka end-effector controller and scene builder, without the gym wrapper."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from latent_gym.envs.franka import scene
from latent_gym.envs.franka.base import HOME_QPOS
from latent_gym.envs.franka.controller import (
    DifferentialIKController,
    EndEffectorControlConfig,
    gripper_to_finger_position,
    rotation_vector,
    solve_home_qpos,
)

DOWN = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def model():
    return scene.build_model(scene.Props())


@pytest.mark.parametrize(
    "field, value",
    [("max_translation", 0.0), ("max_rotation", -1.0), ("damping", float("nan")), ("posture_gain", 1.5), ("max_goal_lead", 0.0)],
)
def test_config_rejects_bad_values_and_quotes_them(field, value):
    with pytest.raises(ValueError, match=field):
        EndEffectorControlConfig(**{field: value})


def test_config_rejects_an_empty_workspace():
    with pytest.raises(ValueError, match="workspace_low"):
        EndEffectorControlConfig(workspace_low=(0.5, 0.0, 0.0), workspace_high=(0.4, 1.0, 1.0))


def test_rotation_vector_recovers_axis_angle():
    angle, axis = 0.4, np.array([0.0, 0.6, 0.8])
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, quat)
    np.testing.assert_allclose(rotation_vector(matrix.reshape(3, 3)), angle * axis, atol=1e-9)


def test_gripper_command_maps_to_finger_travel():
    assert gripper_to_finger_position(-1.0) == pytest.approx(0.04)
    assert gripper_to_finger_position(1.0) == pytest.approx(0.0)
    assert gripper_to_finger_position(0.0) == pytest.approx(0.02)


def test_home_pose_points_the_tool_down_above_the_table(model):
    data = mujoco.MjData(model)
    controller = DifferentialIKController(model, HOME_QPOS)
    data.qpos[controller.qpos_index] = HOME_QPOS
    mujoco.mj_forward(model, data)
    position, rotation = controller.tool_pose(data)
    np.testing.assert_allclose(position, (0.45, 0.0, 0.30), atol=1e-3)
    assert np.linalg.norm(rotation_vector(DOWN @ rotation.T)) < 1e-3


def test_solve_home_qpos_reaches_a_requested_pose(model):
    target = (0.5, 0.1, 0.2)
    q = solve_home_qpos(model, target, DOWN, HOME_QPOS)
    data = mujoco.MjData(model)
    controller = DifferentialIKController(model, HOME_QPOS)
    data.qpos[controller.qpos_index] = q
    mujoco.mj_forward(model, data)
    position, rotation = controller.tool_pose(data)
    np.testing.assert_allclose(position, target, atol=1e-3)
    assert np.linalg.norm(rotation_vector(DOWN @ rotation.T)) < 1e-2


def test_goal_stays_inside_the_workspace_and_near_the_tool(model):
    data = mujoco.MjData(model)
    controller = DifferentialIKController(model, HOME_QPOS)
    data.qpos[controller.qpos_index] = HOME_QPOS
    mujoco.mj_forward(model, data)
    controller.reset(data)
    down = np.array([0, 0, -1.0, 0, 0, 0, 0])
    for _ in range(20):  # without physics the tool never moves: the goal must not run away
        controller.apply(data, down)
    position, _ = controller.tool_pose(data)
    assert controller.goal_position[2] >= position[2] - controller.config.max_goal_lead - 1e-9
    assert controller.goal_position[2] >= controller.config.workspace_low[2]


@pytest.mark.parametrize("binary", [False, True])
def test_binary_gripper_snaps_commands_to_open_or_closed(model, binary):
    data = mujoco.MjData(model)
    controller = DifferentialIKController(model, HOME_QPOS, EndEffectorControlConfig(binary_gripper=binary))
    data.qpos[controller.qpos_index] = HOME_QPOS
    mujoco.mj_forward(model, data)
    controller.reset(data)
    targets = []
    for command in (0.3, -0.2, 0.0):
        controller.apply(data, np.array([0, 0, 0, 0, 0, 0, command]))
        targets.append(float(data.ctrl[controller.finger_actuators[0]]))
    expected = [gripper_to_finger_position(c) for c in ((1.0, -1.0, -1.0) if binary else (0.3, -0.2, 0.0))]
    assert targets == pytest.approx(expected)


def test_missing_gymnasium_robotics_names_the_package(monkeypatch):
    monkeypatch.setattr(scene.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ModuleNotFoundError, match="pip install gymnasium-robotics"):
        scene.franka_mesh_dir()


def test_scene_uses_low_poly_meshes_unless_high_quality():
    fast = scene.build_model(scene.Props(), high_quality_render=False)
    pretty = scene.build_model(scene.Props(), high_quality_render=True)
    assert pretty.nmeshvert > 5 * fast.nmeshvert


def test_look_at_axes_point_the_camera_at_the_target():
    xyaxes = np.array([float(v) for v in scene.look_at_xyaxes((1.0, 0.0, 0.5), (0.0, 0.0, 0.5)).split()])
    right, up = xyaxes[:3], xyaxes[3:]
    forward = -np.cross(right, up)  # MuJoCo cameras look along -z
    np.testing.assert_allclose(forward, (-1.0, 0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(up, (0.0, 0.0, 1.0), atol=1e-6)
