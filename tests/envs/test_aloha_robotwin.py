"""The RoboTwin 2.0-style ALOHA tasks: placement, the acting arm, success conditions and experts."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import latent_gym.envs as lg_envs  # noqa: E402

lg_envs.register_all_envs()
NEW_TASKS = ["AlohaTurnSwitch-v0", "AlohaAdjustBottle-v0", "AlohaPlaceContainerPlate-v0", "AlohaRotateQRCode-v0"]
ARM_SLOTS = {"left": np.r_[0:6], "right": np.r_[7:13]}


def make(name: str) -> gym.Env:
    return gym.make(f"latent_gym/{name}", obs_type="state")


@pytest.mark.parametrize("style", ["fast", "human"])
@pytest.mark.parametrize("name", NEW_TASKS)
def test_expert_succeeds_and_only_the_acting_arm_moves(name, style):
    env = make(name)
    for seed in (0, 1):
        expert = env.unwrapped.make_expert(style=style, seed=seed)
        obs, info = env.reset(seed=seed)
        start = obs[:14].copy()
        assert not info["is_success"]
        idle = "right" if info["acting_arm"] == "left" else "left"
        terminated = truncated = False
        while not (terminated or truncated):
            obs, reward, terminated, truncated, info = env.step(expert(obs))
        assert terminated and info["is_success"] and reward == pytest.approx(1.0)
        np.testing.assert_allclose(obs[ARM_SLOTS[idle]], start[ARM_SLOTS[idle]], atol=0.05)
    env.close()


@pytest.mark.parametrize("name", NEW_TASKS)
def test_both_arms_get_episodes_and_reset_reward_is_low(name):
    env = make(name)
    arms = set()
    for seed in range(8):
        env.reset(seed=seed)
        arms.add(env.unwrapped.acting_arm)
        assert env.unwrapped._reward() < 0.5
    assert arms == {"left", "right"}
    env.close()


def settle(base, steps: int = 25) -> None:
    """Step the physics with the arms holding their rest pose."""
    hold = np.concatenate([[*base.data.qpos[arm.qpos], 1.0] for arm in base.arms]).astype(np.float32)
    for _ in range(steps):
        base.step(hold)


def test_switch_counts_as_flipped_only_past_level_on_the_other_side():
    env = make("AlohaTurnSwitch-v0")
    env.reset(seed=0)
    base = env.unwrapped
    hinge = base._hinge_qpos
    assert not base._is_success()
    base.data.qpos[hinge] = -base.start_sign * 0.05  # just past level: falls on over there
    settle(base)
    assert base._is_success() and base._rocker_angle() == pytest.approx(-base.start_sign * base.REST_ANGLE, abs=0.02)
    env.close()


def test_bottle_success_needs_cap_up_and_off_the_table():
    env = make("AlohaAdjustBottle-v0")
    env.reset(seed=0)
    base = env.unwrapped
    address = base.model.jnt_qposadr[base.model.body("bottle").jntadr[0]]
    base.data.qpos[address : address + 3] = (0.0, 0.5, 0.2)
    for quat, upright in (((1, 0, 0, 0), True), ((0, 1, 0, 0), False)):  # cap up, cap down
        base.data.qpos[address + 3 : address + 7] = quat
        mujoco.mj_forward(base.model, base.data)
        base._contact_pairs = None
        assert base._is_success() is upright
    env.close()


def test_container_success_needs_it_on_the_plate_and_released():
    env = make("AlohaPlaceContainerPlate-v0")
    env.reset(seed=0)
    base = env.unwrapped
    plate = base.body_position("plate")
    base.set_free_body("container", (plate[0] + 0.1, plate[1], 0.0))
    settle(base)
    assert not base._is_success()  # beside the plate
    base.set_free_body("container", (plate[0] + 0.02, plate[1], 0.009))
    settle(base)
    assert base._is_success()
    env.close()


def test_tag_success_needs_its_front_towards_the_operator():
    env = make("AlohaRotateQRCode-v0")
    env.reset(seed=0)
    base = env.unwrapped
    position = base.body_position("tag")
    for yaw, facing in ((0.1, True), (0.5, False), (np.pi, False)):
        base.set_free_body("tag", position, yaw)
        settle(base, 5)
        assert base._is_success() is facing
        assert base.tag_yaw() == pytest.approx(yaw if yaw < np.pi else -np.pi, abs=0.02)
    env.close()
