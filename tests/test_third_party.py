"""Third-party adapters: seeded resets and arguments checked at the boundary (latent_gym/third_party.py)."""

import numpy as np
import pytest

from latent_gym.third_party import ROBOSUITE_INSTALL, make_franka_kitchen, make_gym_aloha, make_metaworld, make_robosuite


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
        (make_gym_aloha, {"image_size": 16, "env_id": None}, "env_id"),
        # make_robosuite checks these before importing robosuite, so they run where it is absent too.
        (make_robosuite, {"image_size": 4}, "image_size"),
        (make_robosuite, {"env_name": ("Lift",)}, "env_name"),
        (make_robosuite, {"robots": ["Panda"]}, "robots"),
        (make_robosuite, {"camera": 0}, "camera"),
        (make_robosuite, {"horizon": 0}, "horizon"),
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
