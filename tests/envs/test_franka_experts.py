"""Scripted experts of the Franka tasks: plan progress, retries, noise and the human and fast styles."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import latent_gym  # noqa: F401
from latent_gym.envs import make_expert
from latent_gym.envs.franka import FRANKA_TASKS
from latent_gym.envs.franka.experts import CLOSED, HumanMotionConfig, body_yaw, minimum_jerk
from latent_gym.envs.franka.pick_place import CUBE_HALF


@pytest.fixture
def lift_env():
    env = gym.make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    yield env
    env.close()


def test_every_franka_task_has_a_plan_and_follows_the_naming_rule():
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


# ---------------------------------------------------------------------------------- styles
FRANKA_IDS = [f"latent_gym/{name}" for name, _, _ in FRANKA_TASKS]


def _episode(env, seed, style, expert_seed=None, max_steps=None):
    """Run one expert episode; returns (actions, tool positions, info, steps)."""
    obs, info = env.reset(seed=seed)
    expert = make_expert(env, style=style)
    if expert_seed is not None:
        expert.reset(seed=expert_seed)
    base = env.unwrapped
    actions, tools = [], [base.tool_pose()[0]]
    for _ in range(max_steps or 10_000):
        action = expert(obs)
        obs, _, terminated, truncated, info = env.step(action)
        actions.append(action)
        tools.append(base.tool_pose()[0])
        if terminated or truncated:
            break
    return np.array(actions), np.array(tools), info, len(actions)


@pytest.mark.parametrize("style", ["human", "fast"])
@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_expert_solves_a_seeded_episode_in_both_styles(env_id, style):
    env = gym.make(env_id, obs_type="state")
    try:
        _, _, info, steps = _episode(env, seed=3, style=style, expert_seed=3)
    finally:
        env.close()
    assert info["is_success"], (env_id, style, steps)


def test_human_style_is_slower_and_smoother_than_fast(lift_env):
    """LiftCube: human episodes last 60-150 steps at a few tenths of a m/s; fast ones move at the action limit."""
    lengths, peak_speeds, peak_action_changes = {}, {}, {}
    for style in ("human", "fast"):
        runs = [_episode(lift_env, seed, style, expert_seed=seed) for seed in range(3)]
        assert all(info["is_success"] for _, _, info, _ in runs)
        lengths[style] = np.mean([steps for *_, steps in runs])
        speeds = [np.linalg.norm(np.diff(tools, axis=0), axis=1) / 0.05 for _, tools, _, _ in runs]
        peak_speeds[style] = max(speed.max() for speed in speeds)
        peak_action_changes[style] = max(np.abs(np.diff(actions[:, :3], axis=0)).max() for actions, *_ in runs)
    assert 60 <= lengths["human"] <= 150, lengths
    assert lengths["fast"] < 20, lengths
    assert peak_speeds["human"] < 0.45, peak_speeds  # a few tenths of a m/s
    assert peak_speeds["fast"] > 0.8, peak_speeds
    assert peak_action_changes["human"] < 0.1 < peak_action_changes["fast"], peak_action_changes


def test_human_style_pauses_when_the_gripper_closes(lift_env):
    actions, tools, info, _ = _episode(lift_env, seed=1, style="human", expert_seed=1)
    assert info["is_success"]
    first_close = int(np.argmax(actions[:, 6] == CLOSED))
    # The tool all but stops (< 3 cm/s, against 20-30 cm/s in transit) while the fingers close and the hand pauses.
    still = np.linalg.norm(np.diff(tools[first_close : first_close + 7], axis=0), axis=1) / 0.05
    assert still.max() < 0.03, still
    assert HumanMotionConfig().gripper_pause_steps[0] >= 3


def test_human_style_is_reproducible_per_seed_and_varies_across_seeds(lift_env):
    first, _, _, _ = _episode(lift_env, seed=2, style="human", expert_seed=11)
    again, _, _, _ = _episode(lift_env, seed=2, style="human", expert_seed=11)
    other, _, _, _ = _episode(lift_env, seed=2, style="human", expert_seed=12)
    np.testing.assert_array_equal(first, again)
    assert len(first) != len(other) or not np.array_equal(first, other)


def test_unseeded_human_expert_follows_the_env_seed(lift_env):
    first, _, _, _ = _episode(lift_env, seed=5, style="human")
    second, _, _, _ = _episode(lift_env, seed=5, style="human")
    np.testing.assert_array_equal(first, second)


def test_bad_style_raises_a_value_error_naming_it(lift_env):
    with pytest.raises(ValueError, match="style"):
        make_expert(lift_env, style="teleop")
    with pytest.raises(ValueError, match="style"):
        lift_env.unwrapped.make_expert(style="slow")


def test_human_motion_config_validates_its_ranges():
    with pytest.raises(ValueError, match="free_speed"):
        HumanMotionConfig(free_speed=(0.3, 0.2))
    with pytest.raises(ValueError, match="gripper_pause_steps"):
        HumanMotionConfig(gripper_pause_steps=(-1, 2))


def test_minimum_jerk_starts_and_ends_at_rest():
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0 and minimum_jerk(0.5) == pytest.approx(0.5)
    assert minimum_jerk(0.01) < 1e-4 and minimum_jerk(0.99) > 1 - 1e-4
    assert minimum_jerk(-1) == 0.0 and minimum_jerk(2) == 1.0
