"""latent_gym.suites: named suites built from the task lists, with fixed seeds."""

import gymnasium as gym
import numpy as np
import pytest

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs.aloha import ALOHA_TASKS
from latent_gym.envs.franka import FRANKA_TASKS
from latent_gym.envs.perturbations import AXES, MAX_LEVEL
from latent_gym.suites import (
    EVAL_SEED_START,
    HARD_KWARGS,
    SuiteEntry,
    UnknownSuiteError,
    get_suite,
    list_suites,
)

FRANKA_IDS = [f"latent_gym/{name}" for name, _, _ in FRANKA_TASKS]
ALOHA_IDS = [f"latent_gym/{name}" for name, _, _ in ALOHA_TASKS]


def test_the_documented_suites_exist():
    assert list_suites() == ["franka-10", "franka-long", "franka-10-plus", "aloha-8-easy", "aloha-8-hard", "aloha-8-plus"]


@pytest.mark.parametrize("name", ["franka-10", "franka-long", "franka-10-plus", "aloha-8-easy", "aloha-8-hard", "aloha-8-plus"])
def test_suites_meet_their_documented_sizes(name):
    suite = get_suite(name)
    assert len(suite.task_ids) >= suite.min_tasks, f"{name}: {len(suite.task_ids)} tasks, documented >= {suite.min_tasks}"
    assert all(env_id in gym.registry for env_id in suite.task_ids)


def test_suites_follow_the_task_lists():
    assert get_suite("franka-10").task_ids == tuple(FRANKA_IDS)
    assert get_suite("aloha-8-easy").task_ids == tuple(ALOHA_IDS)
    assert get_suite("aloha-8-hard").task_ids == tuple(ALOHA_IDS)
    assert all(not entry.kwargs for entry in get_suite("franka-10").entries)
    assert all(dict(entry.kwargs) == dict(HARD_KWARGS) for entry in get_suite("aloha-8-hard").entries)
    long_ids = get_suite("franka-long").task_ids
    assert set(long_ids) <= set(FRANKA_IDS)
    assert all(gym.make(env_id, obs_type="state").unwrapped.long_horizon for env_id in long_ids)


def test_plus_suite_covers_every_axis_and_level_of_every_task():
    suite = get_suite("franka-10-plus")
    settings = {(entry.env_id, *entry.kwargs.items()) for entry in suite.entries}
    expected = {(env_id, (axis, level)) for env_id in FRANKA_IDS for axis in AXES for level in range(1, MAX_LEVEL + 1)}
    assert settings == expected
    assert len(suite.entries) == len(FRANKA_IDS) * len(AXES) * MAX_LEVEL
    assert {entry.label for entry in suite.entries} == {f"{a}={lvl}" for a in AXES for lvl in range(1, MAX_LEVEL + 1)}


def test_seeds_are_fixed_and_apart_from_training_seeds():
    first, again = get_suite("franka-10"), get_suite("franka-10")
    assert first == again and hash(first.entries[0]) == hash(again.entries[0])
    seeds = first.entries[0].seeds
    assert seeds == tuple(range(EVAL_SEED_START, EVAL_SEED_START + 50)) and min(seeds) >= 1_000_000
    assert first.num_episodes == 50 * len(first.task_ids)


def test_an_entry_makes_its_env_and_the_seed_fixes_the_episode():
    entry = get_suite("aloha-8-hard").entries[0]
    runs = []
    for _ in range(2):
        env = entry.make(image_size=32)
        try:
            assert all(getattr(env.unwrapped.perturbations, axis) == level for axis, level in entry.kwargs.items())
            obs, info = env.reset(seed=entry.seeds[0])
            runs.append((obs["pixels"], info["instruction"]))
        finally:
            env.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


def test_entries_are_read_only_and_validated():
    entry = SuiteEntry("latent_gym/FrankaLiftCube-v0", {"light": 1}, (1, 2))
    with pytest.raises(TypeError):
        entry.kwargs["light"] = 3
    with pytest.raises(ValueError, match=r"perturbation 'light'.*got 9"):
        SuiteEntry("latent_gym/FrankaLiftCube-v0", {"light": 9}, (1,))
    with pytest.raises(ValueError, match="seeds must be a non-empty tuple"):
        SuiteEntry("latent_gym/FrankaLiftCube-v0", {}, ())
    with pytest.raises(ValueError, match=r"env_id.*'CartPole-v1'"):
        SuiteEntry("CartPole-v1", {}, (0,))


def test_unknown_suite_is_a_named_error():
    with pytest.raises(UnknownSuiteError, match=r"unknown suite 'libero-90'.*franka-10"):
        get_suite("libero-90")
    assert issubclass(UnknownSuiteError, KeyError)
