"""Task logic of the Franka tasks added for the benchmark suites: success, rewards, instructions."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs.franka import FRANKA_TASKS
from latent_gym.envs.franka.pick_place import CUBE_HALF


@pytest.fixture
def make():
    made: list[gym.Env] = []

    def factory(env_id: str, **kwargs) -> gym.Env:
        made.append(gym.make(f"latent_gym/{env_id}", obs_type="state", **kwargs))
        return made[-1]

    yield factory
    for env in made:
        env.close()


def _settle(env, steps: int = 5):
    """Step with the gripper open and the arm still; returns the last info."""
    hold = np.zeros(7, np.float32)
    hold[6] = -1.0
    for _ in range(steps):
        *_, info = env.step(hold)
    return info


@pytest.mark.parametrize("name", [name for name, _, _ in FRANKA_TASKS])
def test_every_task_has_a_canonical_instruction_and_three_paraphrases(name):
    cls = gym.envs.registration.load_env_creator({n: e for n, e, _ in FRANKA_TASKS}[name])
    instructions = cls.instructions
    assert len(instructions) >= 4 and len(set(instructions)) == len(instructions)
    assert all(isinstance(text, str) and text.strip() == text and text for text in instructions)


def test_only_the_two_step_task_is_long_horizon():
    long = {name for name, entry, _ in FRANKA_TASKS if gym.envs.registration.load_env_creator(entry).long_horizon}
    assert long == {"FrankaOpenDrawerPlaceBlock-v0"}


def test_press_button_needs_the_red_button_and_not_the_blue_one(make):
    env = make("FrankaPressButton-v0")
    env.reset(seed=0)
    base = env.unwrapped
    assert not base._is_success() and base._reward() < 1.0
    base.data.qpos[base._press_qpos["red_button"]] = base.PRESSED + 0.002
    mujoco.mj_forward(base.model, base.data)
    assert base._is_success() and base._reward() == 1.0
    base.data.qpos[base._press_qpos["blue_button"]] = base.PRESSED + 0.002
    mujoco.mj_forward(base.model, base.data)
    assert not base._is_success() and base._reward() == 0.0


def test_released_button_springs_back(make):
    env = make("FrankaPressButton-v0")
    env.reset(seed=1)
    base = env.unwrapped
    base.data.qpos[base._press_qpos["red_button"]] = base.TRAVEL
    info = _settle(env, 10)
    assert info["press_depth"] < 0.002


def test_push_block_succeeds_once_the_block_is_on_the_goal_spot(make):
    env = make("FrankaPushBlock-v0")
    _, info = env.reset(seed=2)
    base = env.unwrapped
    assert 0.12 <= info["block_to_goal"] <= 0.18 + 1e-9 and not info["is_success"]
    goal = base.body_position("goal")
    base.set_free_body("block", (goal[0] + 0.01, goal[1], CUBE_HALF))
    info = _settle(env)
    assert info["is_success"] and info["block_to_goal"] < base.SUCCESS_DISTANCE


def test_stack_bowls_succeeds_with_the_small_bowl_resting_in_the_big_one(make):
    env = make("FrankaStackBowls-v0")
    env.reset(seed=0)
    base = env.unwrapped
    big = base.body_position("big_bowl")
    base.set_free_body("small_bowl", (big[0], big[1], 0.012))
    info = _settle(env, 10)
    assert info["is_success"]
    base.set_free_body("small_bowl", (big[0] + 0.15, big[1], 0.0))  # beside it: not stacked
    assert not _settle(env, 5)["is_success"]


@pytest.mark.parametrize("name", ["FrankaPlaceBlockInDrawer-v0", "FrankaOpenDrawerPlaceBlock-v0"])
def test_block_in_the_open_drawer_is_success_and_on_the_cabinet_top_is_not(name, make):
    env = make(name)
    env.reset(seed=0)
    base = env.unwrapped
    base.data.qpos[base._slide_qpos] = 0.14
    mujoco.mj_forward(base.model, base.data)
    drop = base.drop_point()
    base.set_free_body("block", (drop[0], drop[1], drop[2] + CUBE_HALF + 0.002))
    assert _settle(env)["is_success"]
    top = base.body_position("cabinet") + (0, 0, 0.08 + CUBE_HALF + 0.002)
    base.set_free_body("block", top)
    assert not _settle(env)["is_success"]


def test_open_drawer_place_block_rewards_the_first_step_below_one_half(make):
    env = make("FrankaOpenDrawerPlaceBlock-v0")
    _, info = env.reset(seed=3)
    base = env.unwrapped
    assert info["drawer_opening"] <= 0.02 and not info["drawer_open"]
    assert base._reward() < 0.5
    base.data.qpos[base._slide_qpos] = base.OPEN_DISTANCE + 0.01
    mujoco.mj_forward(base.model, base.data)
    base._contact_pairs = None
    assert 0.5 <= base._reward() < 1.0


def test_new_task_props_stay_cheap_to_simulate(make):
    """Free props add few contacts: a resting scene keeps the contact count small."""
    for name in ("FrankaStackBowls-v0", "FrankaPushBlock-v0", "FrankaPlaceBlockInDrawer-v0"):
        env = make(name)
        env.reset(seed=0)
        _settle(env, 3)
        assert env.unwrapped.data.ncon <= 12, (name, env.unwrapped.data.ncon)
