"""Third-party adapters: seeded resets, arguments checked at the boundary, and their Gymnasium ids
(latent_gym/third_party.py)."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from latent_gym.third_party import (
    ROBOSUITE_INSTALL,
    THIRD_PARTY_IDS,
    make_franka_kitchen,
    make_gym_aloha,
    make_metaworld,
    make_robosuite,
)

METAWORLD_REACH = "latent_gym_third_party/MetaWorld-reach-v3"
KITCHEN = "latent_gym_third_party/FrankaKitchen-v1"
ALOHA = "latent_gym_third_party/AlohaTransferCube-v0"
SUITE_MODULES = {METAWORLD_REACH: "metaworld", KITCHEN: "gymnasium_robotics", ALOHA: "gym_aloha"}
"""An id of each suite installed with latent_gym -> the module its adapter imports."""


def made(env_id: str, **kwargs) -> gym.Env:
    """``gym.make(env_id, ...)``, or a skip with the adapter's install message where its suite is missing."""
    try:
        return gym.make(env_id, **kwargs)
    except ImportError as error:
        pytest.skip(str(error))


def test_metaworld_reset_seed_gives_the_same_state_whatever_ran_before():
    first = make_metaworld("reach-v3", image_size=16)
    reference, _ = first.reset(seed=5)
    for seed in (1, 2):  # other episodes, with steps, in between
        first.reset(seed=seed)
        for _ in range(3):
            first.step(first.action_space.sample())
    again, _ = first.reset(seed=5)
    other = make_metaworld("reach-v3", image_size=16)
    other.reset()
    fresh, _ = other.reset(seed=5)
    try:
        np.testing.assert_array_equal(again["state"], reference["state"])
        np.testing.assert_array_equal(fresh["state"], reference["state"])
        np.testing.assert_array_equal(fresh["pixels"], reference["pixels"])
        assert not np.array_equal(first.reset(seed=6)[0]["state"], reference["state"])
    finally:
        first.close()
        other.close()


@pytest.mark.parametrize(
    "make, kwargs, problem",
    [
        (make_metaworld, {"image_size": "64"}, "image_size"),
        (make_metaworld, {"image_size": 16, "task": 3}, "task"),
        (make_metaworld, {"image_size": 16, "seed": 1.5}, "seed"),
        (make_franka_kitchen, {"image_size": "64"}, "image_size"),
        (make_franka_kitchen, {"image_size": 16, "tasks": "microwave"}, "tasks"),
        (make_franka_kitchen, {"image_size": 16, "tasks": ()}, "tasks"),
        (make_gym_aloha, {"image_size": True}, "image_size"),
        (make_franka_kitchen, {"image_size": 16, "obs_type": "agent_pos"}, "obs_type"),
        (make_gym_aloha, {"image_size": 16, "env_id": None}, "env_id"),
        (make_gym_aloha, {"image_size": 16, "render_mode": "human"}, "render_mode"),
        # make_robosuite checks these before importing robosuite, so they run where it is absent too.
        (make_robosuite, {"image_size": 4}, "image_size"),
        (make_robosuite, {"env_name": ("Lift",)}, "env_name"),
        (make_robosuite, {"robots": ["Panda"]}, "robots"),
        (make_robosuite, {"camera": 0}, "camera"),
        (make_robosuite, {"horizon": 0}, "horizon"),
        (make_robosuite, {"obs_type": "state"}, "obs_type"),
        (make_robosuite, {"model_seed": None}, "model_seed"),
        (make_robosuite, {"hard_reset": True}, "hard_reset is set by the adapter"),
        (make_robosuite, {"seed": 3}, r"seed is set by the adapter \(seed it with model_seed="),
    ],
)
def test_wrong_argument_types_are_named_before_the_suite_sees_them(make, kwargs, problem):
    with pytest.raises((TypeError, ValueError), match=rf"{make.__name__}: {problem}"):
        make(**kwargs)


def test_missing_robosuite_names_the_install_that_keeps_numpy_2(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "robosuite", None)  # what `import robosuite` sees where it is absent
    with pytest.raises(ImportError, match="pip install --no-deps robosuite==1.5.2") as error:
        make_robosuite("Lift")
    assert ROBOSUITE_INSTALL in str(error.value)


# ------------------------------------------------------------------------------------ the ids
def test_importing_latent_gym_registers_the_ids_and_imports_no_suite():
    code = (
        "import sys, gymnasium as gym, latent_gym\n"
        "from latent_gym.third_party import THIRD_PARTY_IDS\n"
        "assert all(env_id in gym.registry for env_id in THIRD_PARTY_IDS), 'unregistered'\n"
        "print(sorted(m for m in ('metaworld', 'gymnasium_robotics', 'gym_aloha', 'robosuite', 'mujoco', 'cv2') if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
    assert {METAWORLD_REACH, KITCHEN, ALOHA, "latent_gym_third_party/Robosuite-Lift-v0"} <= set(THIRD_PARTY_IDS)
    assert not [env_id for env_id in THIRD_PARTY_IDS if env_id.startswith("latent_gym/")]


def test_the_meta_world_ids_are_its_fifty_tasks():
    from latent_gym.third_party import METAWORLD_TASKS

    env_dict = pytest.importorskip("metaworld.env_dict", reason="metaworld is not installed")
    assert list(METAWORLD_TASKS) == list(env_dict.ALL_V3_ENVIRONMENTS)
    assert [f"latent_gym_third_party/MetaWorld-{task}" for task in METAWORLD_TASKS] == list(THIRD_PARTY_IDS[:50])


@pytest.mark.parametrize("obs_type, state_key", [("pixels", None), ("pixels_state", "state"), ("pixels_agent_pos", "agent_pos")])
@pytest.mark.parametrize(
    "env_id, kwargs, instruction",
    [(METAWORLD_REACH, {}, "reach-v3"), (KITCHEN, {"tasks": ["microwave", "kettle"]}, "microwave and kettle"),
     (ALOHA, {}, "transfer_cube")],
)  # fmt: skip
def test_an_id_observes_what_obs_type_asks_and_names_its_task(env_id, kwargs, instruction, obs_type, state_key):
    env = made(env_id, image_size=16, obs_type=obs_type, render_mode="rgb_array", max_episode_steps=3, **kwargs)
    try:
        obs, info = env.reset(seed=0)
        assert sorted(obs) == sorted(["pixels", *([state_key] if state_key else [])]) == sorted(env.observation_space)
        assert obs["pixels"].shape == (16, 16, 3) and info["instruction"] == instruction
        assert env.spec.id == env_id and env.spec.max_episode_steps == 3
        for _ in range(3):
            obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert truncated and isinstance(info["is_success"], bool)
        np.testing.assert_array_equal(env.render(), obs["pixels"])
    finally:
        env.close()


@pytest.mark.parametrize("obs_type", ["pixels", "pixels_state"])
@pytest.mark.parametrize("env_id", [METAWORLD_REACH, KITCHEN])  # gym-aloha's own reset() after a seeded one is not reproducible
def test_check_env_passes(env_id, obs_type):
    env = made(env_id, image_size=16, obs_type=obs_type, render_mode="rgb_array")
    adapter = env.env.env  # inside gym.make's order and env checks
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the suites' own env checkers warn about their own spaces
        check_env(adapter)
    env.close()


def test_the_meta_world_expert_drives_its_id_whatever_it_observes():
    from latent_gym.data.policies import MetaworldExpert, has_scripted_expert, seed_expert
    from latent_gym.envs import make_expert

    env = made(METAWORLD_REACH, image_size=16, obs_type="pixels")
    reference = make_metaworld("reach-v3", image_size=16)
    try:
        obs, _ = env.reset(seed=3)
        state, _ = reference.reset(seed=3)
        expert = seed_expert(make_expert(env, noise=0.0), seed=3)
        np.testing.assert_array_equal(expert(obs), MetaworldExpert("reach-v3", 0.0, 3)(state["state"]))
        assert has_scripted_expert(METAWORLD_REACH)
    finally:
        env.close()
        reference.close()


def test_an_id_without_an_expert_says_so():
    from latent_gym.data.policies import has_scripted_expert
    from latent_gym.envs import make_expert

    env = made(KITCHEN, image_size=16)
    try:
        with pytest.raises(TypeError, match="KitchenEnv has no scripted expert"):
            make_expert(env)
        assert not has_scripted_expert(KITCHEN)
    finally:
        env.close()


@pytest.mark.parametrize("env_id, module, install", [(METAWORLD_REACH, "metaworld", "pip install metaworld==3.1.1"),
                                                      (KITCHEN, "gymnasium_robotics", "pip install gymnasium-robotics==1.4.2")])  # fmt: skip
def test_an_id_whose_suite_is_missing_fails_at_make_with_its_install(env_id, module, install, monkeypatch):
    monkeypatch.setitem(sys.modules, module, None)  # what `import module` sees where it is absent
    with pytest.raises(ImportError, match=f"{module} is not importable .*install it with `{install}`"):
        gym.make(env_id)


@pytest.mark.parametrize("kwargs, problem", [({"obs_type": "state"}, "obs_type must be one of"),
                                             ({"render_mode": "human"}, "render_mode must be 'rgb_array' or None")])  # fmt: skip
def test_an_id_names_an_observation_or_render_mode_it_cannot_give(kwargs, problem):
    with pytest.raises(ValueError, match=f"make_metaworld: {problem}"):
        gym.make(METAWORLD_REACH, **kwargs)
