"""Annotate / Score / LatentActionSpace on Meta-World MT1, FrankaKitchen-v1, gym-aloha and robosuite (where installed)."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from latent_gym.third_party import ROBOSUITE_INSTALL, make_third_party_env

SUITE_MODULES = {
    "metaworld": "metaworld",
    "franka_kitchen": "gymnasium_robotics",
    "gym_aloha": "gym_aloha",
    "robosuite": "robosuite",
}


def require_suite(suite: str) -> None:
    """Skip unless ``suite``'s package imports (robosuite is installed apart: the reason says how)."""
    module = SUITE_MODULES[suite]
    pytest.importorskip(module, reason=f"{module} does not import" + (f"; {ROBOSUITE_INSTALL}" if suite == "robosuite" else ""))


def load_example():
    path = Path(__file__).parents[2] / "examples" / "third_party_envs.py"
    spec = importlib.util.spec_from_file_location("third_party_envs_example", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass resolves annotations through sys.modules
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("suite", sorted(SUITE_MODULES))
def test_adapter_gives_square_pixels_state_and_a_success_flag(suite):
    require_suite(suite)
    env = make_third_party_env(suite, image_size=16)
    try:
        # Only the pixels are checked against the space: Meta-World's own state leaves its bounds.
        obs, info = env.reset(seed=0)
        assert env.observation_space["pixels"].contains(obs["pixels"]) and obs["pixels"].shape == (16, 16, 3)
        assert np.shape(obs["state"]) == env.observation_space["state"].shape and isinstance(info["is_success"], bool)
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert env.observation_space["pixels"].contains(obs["pixels"]) and isinstance(info["is_success"], bool)
        assert obs["pixels"].std() > 0, "a rendered scene is not a flat image"
        np.testing.assert_array_equal(env.render(), obs["pixels"])
    finally:
        env.close()


def test_metaworld_frames_are_upright():
    pytest.importorskip("metaworld")
    env = make_third_party_env("metaworld", image_size=32)
    try:
        obs, _ = env.reset(seed=0)
        # The table fills the lower part of the corner view; the top holds the lighter backdrop.
        pixels = obs["pixels"].astype(float)
        assert pixels[:8].mean() != pytest.approx(pixels[-8:].mean(), abs=1.0)
    finally:
        env.close()


@pytest.mark.parametrize("suite", sorted(SUITE_MODULES))
def test_example_runs_all_three_wrappers(suite):
    require_suite(suite)
    result = load_example().run_suite(suite, image_size=16, steps=4)
    env = make_third_party_env(suite, image_size=16)
    action_dim = env.action_space.shape[0]
    env.close()
    assert result["latent_action_shape"] == [8] and result["physical_action_shape"] == [action_dim]
    assert result["lam_metrics"]["steps"] == 4 and np.isfinite(result["decoder_val_mse"])


def test_example_flags_come_from_its_dataclass(capsys):
    from latent_gym.cli import parse_script_args

    args_type = load_example().Args
    args = parse_script_args(args_type, ["--suites", "gym_aloha", "metaworld", "--steps", "3"])
    assert args.suites == ("gym_aloha", "metaworld") and args.steps == 3 and args.image_size == 32 and args.lam is None
    assert "robosuite" not in parse_script_args(args_type, []).suites, "robosuite runs only when asked (installed apart)"
    with pytest.raises(SystemExit) as exit_info:
        parse_script_args(args_type, ["--suites", "no_such_suite"])
    assert exit_info.value.code == 2 and "no_such_suite" in capsys.readouterr().err
