"""Env kwargs are checked against what an id's constructor takes, and bad ones are named (one ValueError)."""

import gymnasium as gym
import pytest

import fakes.envs  # noqa: F401  (registers the fake ids)
import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs.registration import MAKE_KWARGS, EnvKwargsError, check_env_kwargs, env_kwarg_names, make_env

PRESS = "latent_gym/FrankaPressButton-v0"


def test_the_names_follow_kwargs_up_the_bases_and_add_gym_makes_own():
    names = env_kwarg_names(PRESS)
    assert {"control", "robot_init_noise", "image_size", "light", *MAKE_KWARGS} <= set(names) and "self" not in names
    assert env_kwarg_names("CartPole-v1") == ("disable_env_checker", "max_episode_steps", "render_mode", "sutton_barto_reward")
    assert env_kwarg_names("latent_gym/Latent-FrankaPressButton-v0") is None  # **task_kwargs: told only when made


def test_an_unknown_kwarg_names_the_env_and_what_it_accepts():
    with pytest.raises(
        EnvKwargsError, match=r"FrankaPressButton-v0 takes no env kwarg\(s\) \['no_such_kwarg'\]; it accepts: .*image_size"
    ) as caught:
        check_env_kwargs(PRESS, {"no_such_kwarg": 1, "image_size": 16})
    assert isinstance(caught.value, ValueError) and caught.value.unknown == ("no_such_kwarg",)
    check_env_kwargs(PRESS, {"image_size": 16, "max_episode_steps": 4, "render_mode": "rgb_array", "disable_env_checker": True})


@pytest.mark.parametrize("kwargs", [{"cameras": 5}, {"max_episode_steps": "5"}, {"control": {"damping": 1}}])
def test_a_value_of_the_wrong_type_is_named(kwargs):
    with pytest.raises(
        EnvKwargsError, match=rf"{PRESS} cannot be made with env kwargs {{'image_size': 16, '{next(iter(kwargs))}'"
    ) as caught:
        make_env(PRESS, image_size=16, **kwargs)
    assert caught.value.unknown == ()


def _fake_pixels(**kwargs):
    return fakes.envs.FakePixelEnv(**kwargs)


def test_an_entry_point_taking_any_kwargs_is_named_when_made(tmp_path):
    gym.register("AnyKwargsFakePixels-v0", entry_point=_fake_pixels)
    try:
        assert env_kwarg_names("AnyKwargsFakePixels-v0") is None
        with pytest.raises(EnvKwargsError, match=r"AnyKwargsFakePixels-v0 cannot be made .*'no_such_kwarg'") as caught:
            make_env("AnyKwargsFakePixels-v0", image_size=16, no_such_kwarg=1)
        assert caught.value.unknown == ("no_such_kwarg",)
        make_env("AnyKwargsFakePixels-v0", image_size=16).close()
    finally:
        del gym.registry["AnyKwargsFakePixels-v0"]
    # A latent id checks its task's kwargs before it loads any model.
    with pytest.raises(EnvKwargsError, match=r"latent_gym/FrankaPressButton-v0 takes no env kwarg\(s\) \['no_such_kwarg'\]"):
        gym.make("latent_gym/Latent-FrankaPressButton-v0", lam=str(tmp_path), decoder=str(tmp_path), no_such_kwarg=1)
