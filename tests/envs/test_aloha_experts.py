"""ALOHA inverse kinematics and scripted experts."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import latent_gym.envs as lg_envs  # noqa: E402
from latent_gym.envs.aloha.experts import Waypoint, gripper_quat, interpolate  # noqa: E402
from latent_gym.envs.aloha.ik import ArmIK  # noqa: E402

lg_envs.register_all_envs()

# Success rates the issue asks for over 50 episodes; the slow test runs fewer episodes.
REQUIRED_SUCCESS = {
    "AlohaTransferCube-v0": 0.9,
    "AlohaInsertion-v0": 0.6,
    "AlohaLiftPot-v0": 0.8,
    "AlohaPressStapler-v0": 0.8,
    "AlohaTurnSwitch-v0": 0.9,
    "AlohaAdjustBottle-v0": 0.9,
    "AlohaPlaceContainerPlate-v0": 0.9,
    "AlohaRotateQRCode-v0": 0.9,
}


def state_env(name: str) -> gym.Env:
    return gym.make(f"latent_gym/{name}", obs_type="state")


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_reaches_poses_of_random_reachable_configurations(side):
    env = state_env("AlohaTransferCube-v0")
    base = env.unwrapped
    env.reset(seed=0)
    arm = base.arms[0 if side == "left" else 1]
    solver = ArmIK(base.model, arm)
    rng = np.random.default_rng(0)
    probe = mujoco.MjData(base.model)
    for _ in range(5):
        # A pose the arm can reach: forward kinematics of a joint configuration near the rest pose.
        target_joints = base.data.qpos[arm.qpos] + rng.uniform(-0.4, 0.4, 6)
        probe.qpos[:] = base.data.qpos
        probe.qpos[arm.qpos] = target_joints
        mujoco.mj_kinematics(base.model, probe)
        position = probe.site_xpos[arm.pinch_site].copy()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, probe.site_xmat[arm.pinch_site])
        joints, error = solver.solve(position, quat, base.data.qpos[arm.qpos], max_iterations=200)
        assert error < 2e-3
        probe.qpos[arm.qpos] = joints
        mujoco.mj_kinematics(base.model, probe)
        np.testing.assert_allclose(probe.site_xpos[arm.pinch_site], position, atol=2e-3)
        assert np.all(joints >= arm.joint_range[:, 0]) and np.all(joints <= arm.joint_range[:, 1])
    env.close()


def test_interpolation_hits_waypoints_and_holds_the_last():
    down = gripper_quat([0, 0, -1], [0, 1, 0])
    level = gripper_quat([1, 0, 0], [0, 1, 0])
    path = [Waypoint(0, (0.0, 0.0, 0.0), level, 1.0), Waypoint(10, (0.1, 0.0, 0.2), down, 0.0)]
    position, quat, gripper = interpolate(path, 5)
    np.testing.assert_allclose(position, (0.05, 0.0, 0.1))
    assert gripper == pytest.approx(0.5)
    assert np.linalg.norm(quat) == pytest.approx(1.0)
    position, quat, gripper = interpolate(path, 30)
    np.testing.assert_allclose(position, (0.1, 0.0, 0.2))
    np.testing.assert_allclose(quat, down)


def test_gripper_quat_axes():
    quat = np.array(gripper_quat([0, 0, -1], [0, 1, 0]))
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, quat)
    rotation = rotation.reshape(3, 3)
    np.testing.assert_allclose(rotation[:, 0], (0, 0, -1), atol=1e-9)
    np.testing.assert_allclose(rotation[:, 1], (0, 1, 0), atol=1e-9)


def test_negative_noise_is_rejected():
    env = state_env("AlohaLiftPot-v0")
    with pytest.raises(ValueError, match="noise"):
        lg_envs.make_expert(env, noise=-0.1)
    env.close()


def test_noisy_actions_stay_in_bounds_and_are_reproducible():
    env = state_env("AlohaLiftPot-v0")
    obs, _ = env.reset(seed=0)
    clean = lg_envs.make_expert(env)(obs)
    noisy = [env.unwrapped.make_expert(noise=0.05, seed=3)(obs) for _ in range(2)]
    np.testing.assert_array_equal(noisy[0], noisy[1])
    assert not np.allclose(noisy[0], clean)
    for action in (clean, noisy[0]):
        assert action.dtype == np.float32 and env.action_space.contains(action)
    env.close()


def test_expert_replans_on_a_new_episode():
    env = state_env("AlohaTransferCube-v0")
    expert = lg_envs.make_expert(env)
    obs, _ = env.reset(seed=0)
    for _ in range(60):
        obs, *_ = env.step(expert(obs))
    first_episode_action = expert(obs)
    obs, _ = env.reset(seed=5)
    # Step 0 of the new episode starts from the rest pose, not from step 60 of the old plan.
    action = expert(obs)
    assert not np.allclose(action, first_episode_action)
    np.testing.assert_allclose(action[:6], env.unwrapped.data.qpos[env.unwrapped.arms[0].qpos], atol=0.05)
    env.close()


def success_rate(name: str, episodes: int, first_seed: int = 0, style: str = "human") -> float:
    env = state_env(name)
    expert = env.unwrapped.make_expert(style=style)
    successes = 0
    for seed in range(first_seed, first_seed + episodes):
        obs, info = env.reset(seed=seed)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(expert(obs))
        successes += bool(info["is_success"])
    env.close()
    return successes / episodes


@pytest.mark.slow
@pytest.mark.parametrize("style", ["human", "fast"])
@pytest.mark.parametrize("name", list(REQUIRED_SUCCESS))
def test_expert_success_rate(name, style):
    # Seeds 1000+ are not the ones the experts were tuned on.
    assert success_rate(name, episodes=10, first_seed=1000, style=style) >= REQUIRED_SUCCESS[name]
