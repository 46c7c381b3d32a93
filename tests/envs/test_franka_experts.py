"""Scripted experts of the Franka tasks: plan progress, retries and noise."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import latent_gym  # noqa: F401
from latent_gym.envs import make_expert
from latent_gym.envs.franka.experts import body_yaw
from latent_gym.envs.franka.pick_place import CUBE_HALF


@pytest.fixture
def lift_env():
    env = gym.make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    yield env
    env.close()


def test_every_franka_task_has_a_plan_and_follows_the_naming_rule():
    from latent_gym.envs.franka import FRANKA_TASKS
    from latent_gym.envs.franka.base import FrankaTaskEnv

    for name, entry_point, _ in FRANKA_TASKS:
        cls = gym.envs.registration.load_env_creator(entry_point)
        assert cls.__name__ == name.removesuffix("-v0") + "Env"
        assert cls.expert_plan is not FrankaTaskEnv.expert_plan, name


def test_body_yaw_is_folded_into_a_quarter_turn(lift_env):
    lift_env.reset(seed=0)
    base = lift_env.unwrapped
    for yaw in (0.3, 0.3 + np.pi / 2, 0.3 - np.pi):
        base.set_free_body("cube", (0.5, 0.0, CUBE_HALF), yaw)
        mujoco.mj_kinematics(base.model, base.data)
        assert body_yaw(base, "cube") == pytest.approx(0.3, abs=1e-6)


@pytest.mark.parametrize("style", ["human", "fast"])
def test_expert_restarts_when_the_held_cube_is_taken_away(lift_env, style):
    obs, _ = lift_env.reset(seed=3)
    base = lift_env.unwrapped
    expert = make_expert(lift_env, style=style)
    while expert.phase < 3:  # until the cube is grasped and lifting starts
        obs, *_ = lift_env.step(expert(obs))
    base.set_free_body("cube", (0.45, -0.1, CUBE_HALF), 0.0)  # snatch it onto the table
    for _ in range(3):
        obs, *_ = lift_env.step(expert(obs))
    assert expert.phase <= 1  # back to approaching the cube
    for _ in range(150):
        obs, _, terminated, _, info = lift_env.step(expert(obs))
        if terminated:
            break
    assert info["is_success"]


def test_noise_is_reproducible_with_a_seed(lift_env):
    obs, _ = lift_env.reset(seed=0)
    first = make_expert(lift_env, noise=0.2)
    first.reset(seed=5)
    second = make_expert(lift_env, noise=0.2)
    second.reset(seed=5)
    np.testing.assert_array_equal(first(obs), second(obs))


def test_unseeded_noise_follows_the_env_seed_without_consuming_it(lift_env):
    lift_env.reset(seed=4)
    first = make_expert(lift_env, noise=0.2)(None)
    after_first = lift_env.unwrapped.np_random.random()
    lift_env.reset(seed=4)
    second = make_expert(lift_env, noise=0.2)(None)
    assert lift_env.unwrapped.np_random.random() == after_first  # env stream untouched
    np.testing.assert_array_equal(first, second)
