"""The ALOHA task envs: Gymnasium API, spaces, cameras, determinism, termination."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import latent_gym.envs as lg_envs  # noqa: E402
from latent_gym.envs.aloha import ALOHA_TASKS  # noqa: E402
from latent_gym.envs.aloha.scene import ARM_JOINTS, HOME_ARM_QPOS  # noqa: E402

lg_envs.register_all_envs()
ALOHA_IDS = [f"latent_gym/{name}" for name, _, _ in ALOHA_TASKS]


def make(env_id: str, **kwargs) -> gym.Env:
    kwargs.setdefault("obs_type", "state")
    kwargs.setdefault("image_size", 32)
    return gym.make(env_id, **kwargs)


def home_action() -> np.ndarray:
    return np.tile(np.r_[HOME_ARM_QPOS, 1.0], 2).astype(np.float32)


def test_suite_has_the_eight_tasks_with_a_400_step_horizon():
    names = [name for name, _, _ in ALOHA_TASKS]
    assert names == [
        "AlohaTransferCube-v0", "AlohaInsertion-v0", "AlohaLiftPot-v0", "AlohaPressStapler-v0",
        "AlohaTurnSwitch-v0", "AlohaAdjustBottle-v0", "AlohaPlaceContainerPlate-v0", "AlohaRotateQRCode-v0",
    ]  # fmt: skip
    for name, entry_point, horizon in ALOHA_TASKS:
        assert horizon == 400
        # One naming rule: the class is the id without its version, plus "Env".
        assert entry_point.rsplit(":", 1)[1] == name.split("-v")[0] + "Env"


@pytest.mark.parametrize("env_id", ALOHA_IDS)
def test_every_task_declares_a_canonical_instruction_and_paraphrases(env_id):
    env = make(env_id)
    instructions = type(env.unwrapped).instructions
    assert len(instructions) >= 4 and len(set(instructions)) == len(instructions)
    assert all(isinstance(text, str) and text.strip() == text and len(text.split()) >= 3 for text in instructions)
    env.close()


@pytest.mark.parametrize("env_id", ALOHA_IDS)
def test_check_env_passes(env_id):
    env = make(env_id, obs_type="state")
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    env = make(env_id, obs_type="pixels_state", cameras=["top", "right_wrist"], render_mode="rgb_array")
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", ALOHA_IDS)
def test_action_bounds_are_the_joint_limits(env_id):
    env = make(env_id)
    base = env.unwrapped
    space = env.action_space
    assert space.shape == (14,) and space.dtype == np.float32
    for side, offset in (("left", 0), ("right", 7)):
        limits = np.array([base.model.joint(f"{side}_{name}").range for name in ARM_JOINTS])
        np.testing.assert_allclose(space.low[offset : offset + 6], limits[:, 0], rtol=1e-6)
        np.testing.assert_allclose(space.high[offset : offset + 6], limits[:, 1], rtol=1e-6)
        assert (space.low[offset + 6], space.high[offset + 6]) == (0.0, 1.0)
    # The true limits, not gym-aloha's [-1, 1]: the waist turns +-pi.
    assert space.high[0] == pytest.approx(3.14158, abs=1e-5)
    env.close()


def test_rate_and_state_layout():
    env = make(ALOHA_IDS[0])
    base = env.unwrapped
    assert env.metadata["render_fps"] == 50
    assert base.n_substeps * base.model.opt.timestep == pytest.approx(0.02)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (28,)
    # Holding the rest pose: positions settle on it, velocities go to zero, grippers stay open.
    for _ in range(25):
        obs, *_ = env.step(home_action())
    np.testing.assert_allclose(obs[:14], home_action(), atol=0.03)
    np.testing.assert_allclose(obs[14:], 0.0, atol=0.05)
    # Closing the left gripper shows up in the left gripper slot only.
    action = home_action()
    action[6] = 0.0
    for _ in range(25):
        obs, *_ = env.step(action)
    assert obs[6] < 0.1 and obs[13] > 0.9
    env.close()


@pytest.mark.parametrize("bad", [np.zeros(13), np.zeros((2, 14)), np.full(14, np.nan), np.r_[np.zeros(13), np.inf]])
def test_bad_actions_raise_value_error(bad):
    env = make(ALOHA_IDS[0])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step(bad)
    env.close()


@pytest.mark.parametrize("env_id", ALOHA_IDS)
def test_same_seed_same_frames(env_id):
    def rollout(seed: int) -> list[np.ndarray]:
        env = make(env_id, obs_type="pixels")
        env.action_space.seed(123)
        obs, _ = env.reset(seed=seed)
        frames = [obs["pixels"]]
        for _ in range(3):
            obs, *_ = env.step(env.action_space.sample())
            frames.append(obs["pixels"])
        env.close()
        return frames

    first, again, other = rollout(7), rollout(7), rollout(8)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    # A different seed moves the props, which shows in the very first frame.
    assert not np.array_equal(first[0], other[0])


def test_reset_randomizes_object_poses():
    env = make("latent_gym/AlohaTransferCube-v0")
    positions = []
    for seed in range(5):
        env.reset(seed=seed)
        positions.append(env.unwrapped.body_position("cube"))
    assert len({tuple(np.round(p, 6)) for p in positions}) == 5
    positions = np.array(positions)
    assert np.all(positions[:, 0] >= 0.0) and np.all(positions[:, 0] <= 0.2)
    env.close()


def test_camera_dict_renders_only_requested_cameras(monkeypatch):
    env = make(ALOHA_IDS[0], obs_type="pixels", cameras=("top", "left_wrist"))
    rendered = []
    original = type(env.unwrapped).render_camera

    def recording(self, camera):
        rendered.append(camera)
        return original(self, camera)

    monkeypatch.setattr(type(env.unwrapped), "render_camera", recording)
    obs, _ = env.reset(seed=0)
    assert set(obs["pixels"]) == {"top", "left_wrist"}
    for image in obs["pixels"].values():
        assert image.shape == (32, 32, 3) and image.dtype == np.uint8
    assert sorted(rendered) == ["left_wrist", "top"]
    env.close()


def test_every_camera_renders_and_unknown_camera_is_rejected():
    cameras = ("top", "angle", "front_close", "left_wrist", "right_wrist")
    env = make(ALOHA_IDS[0], obs_type="pixels", cameras=cameras)
    obs, _ = env.reset(seed=0)
    # Distinct viewpoints give distinct images.
    images = [obs["pixels"][name] for name in cameras]
    assert all(not np.array_equal(a, b) for i, a in enumerate(images) for b in images[i + 1 :])
    env.close()
    with pytest.raises(ValueError, match="unknown camera"):
        make(ALOHA_IDS[0], obs_type="pixels", cameras="wrist")


def test_top_camera_is_upright():
    """A cube at +x (right arm's side), +y (away from the operator) shows up top right."""
    env = make("latent_gym/AlohaTransferCube-v0", obs_type="pixels", image_size=64, render_mode="rgb_array")
    env.reset(seed=0)
    base = env.unwrapped
    base.set_free_body("cube", (0.25, 0.7, 0.02))
    import mujoco

    mujoco.mj_forward(base.model, base.data)
    image = env.render().astype(int)
    red = (image[..., 0] > 150) & (image[..., 1] < 80) & (image[..., 2] < 80)
    rows, cols = np.nonzero(red)
    assert len(rows) > 0
    assert cols.mean() > 32 and rows.mean() < 32
    env.close()


def test_time_limit_truncates():
    env = make("latent_gym/AlohaLiftPot-v0")
    env.reset(seed=0)
    for step in range(400):  # noqa: B007 - step is read after the loop
        _, _, terminated, truncated, info = env.step(home_action())
        assert not terminated and not info["is_success"]
        if truncated:
            break
    assert truncated and step == 399
    env.close()


@pytest.mark.parametrize("terminate_on_success", [True, False])
def test_success_terminates_when_configured(terminate_on_success):
    env = make("latent_gym/AlohaPressStapler-v0", terminate_on_success=terminate_on_success)
    expert = lg_envs.make_expert(env)
    obs, info = env.reset(seed=0)
    assert not info["is_success"]
    for _ in range(150):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        if info["is_success"]:
            break
    assert info["is_success"] and reward == pytest.approx(1.0)
    assert terminated is terminate_on_success
    env.close()


def test_async_vector_env_runs_every_id():
    # All ALOHA tasks share their spaces, so one vector env can hold one of each.
    vector = gym.vector.AsyncVectorEnv([lambda env_id=env_id: make(env_id) for env_id in ALOHA_IDS])
    obs, infos = vector.reset(seed=0)
    assert obs.shape == (len(ALOHA_IDS), 28)
    for _ in range(3):
        obs, rewards, terminated, truncated, infos = vector.step(vector.action_space.sample())
    assert obs.shape == (len(ALOHA_IDS), 28) and np.all(np.isfinite(obs))
    assert rewards.shape == (len(ALOHA_IDS),)
    vector.close()


def test_close_is_idempotent_after_rendering():
    env = make(ALOHA_IDS[0], obs_type="pixels")
    env.reset(seed=0)
    env.close()
    env.close()


def test_render_quality_does_not_change_physics():
    trajectories = []
    for high_quality_render in (False, True):
        env = make("latent_gym/AlohaLiftPot-v0", high_quality_render=high_quality_render)
        expert = lg_envs.make_expert(env)
        obs, _ = env.reset(seed=4)
        states = [obs]
        for _ in range(90):  # through the grasp, so finger contacts are part of it
            obs, *_ = env.step(expert(obs))
            states.append(obs)
        trajectories.append(np.array(states))
        env.close()
    np.testing.assert_array_equal(trajectories[0], trajectories[1])
