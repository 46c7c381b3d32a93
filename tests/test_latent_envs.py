"""Registered latent ids: gym.make("latent_gym/Latent-<Task>", lam=DIR, decoder=FILE)."""

import gymnasium as gym
import numpy as np
import pytest

import latent_gym  # noqa: F401  (registers the task ids)
from latent_gym.decoders import DecoderConfig, LatentActionDecoder, save_decoder
from latent_gym.latent_envs import latent_env_id, make_latent_vec_env, register_latent_envs

TASK = "latent_gym/FrankaLiftCube-v0"
LATENT = "latent_gym/Latent-FrankaLiftCube-v0"


@pytest.fixture(scope="module")
def lam_dir(tmp_path_factory):
    from latent_gym.lam import LAMConfig, build, save

    model = build(LAMConfig(paradigm="lapo", regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2))
    return str(save(model, tmp_path_factory.mktemp("lam") / "lapo"))


def saved_decoder(path, latent_dim=4, action_dim=7, condition_on_obs=False) -> str:
    decoder = LatentActionDecoder(
        DecoderConfig(latent_dim, action_dim, hidden_sizes=(8,), condition_on_obs=condition_on_obs, obs_image_size=16)
    )
    rng = np.random.default_rng(0)
    decoder.set_statistics(rng.normal(size=(30, latent_dim)), rng.uniform(-1, 1, (30, action_dim)))
    return str(save_decoder(decoder, path))


def test_every_task_id_gets_a_latent_id_once():
    tasks = [env_id for env_id in gym.registry if env_id.startswith("latent_gym/") and "/Latent-" not in env_id]
    assert TASK in tasks
    latent_ids = register_latent_envs()
    assert sorted(latent_ids) == sorted(latent_env_id(task) for task in tasks)
    assert register_latent_envs() == latent_ids  # idempotent
    with pytest.raises(ValueError, match="not a latent_gym task id"):
        latent_env_id("CartPole-v1")


def test_make_gives_the_task_in_the_decoders_latent_space(lam_dir, tmp_path):
    from stable_baselines3.common.env_checker import check_env

    register_latent_envs()
    env = gym.make(LATENT, lam=lam_dir, decoder=saved_decoder(tmp_path / "d"), obs_type="state", image_size=32)
    assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["physical_action"].shape == (7,) and np.all(np.abs(info["physical_action"]) <= 1)
    check_env(env, warn=True)
    env.close()


def test_annotation_scoring_and_an_obs_conditioned_decoder_get_frames_from_render(lam_dir, tmp_path):
    register_latent_envs()
    decoder = saved_decoder(tmp_path / "d", condition_on_obs=True)
    env = gym.make(LATENT, lam=lam_dir, decoder=decoder, annotate=True, score=True, obs_type="state", image_size=32)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert info["latent_action"].shape == (4,)
    while "lam_metrics" not in info:  # scoring is deferred to the episode's end
        _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert info["lam_metrics"]["steps"] == info["lam_metrics"]["scored_steps"] + info["lam_metrics"]["identical_frame_steps"] > 0
    env.close()


def test_missing_or_mismatched_checkpoints_are_named(lam_dir, tmp_path):
    register_latent_envs()
    with pytest.raises(ValueError, match="needs lam and decoder"):
        gym.make(LATENT)
    with pytest.raises(ValueError, match="needs decoder"):
        gym.make(LATENT, lam=lam_dir)
    with pytest.raises(FileNotFoundError, match="LAM checkpoint directory 'no/such/lam'"):
        gym.make(LATENT, lam="no/such/lam", decoder=saved_decoder(tmp_path / "d"))
    with pytest.raises(ValueError, match=r"6-dim latents.*latent_dim is 4"):
        gym.make(LATENT, lam=lam_dir, decoder=saved_decoder(tmp_path / "d6", latent_dim=6))
    with pytest.raises(ValueError, match=r"14-dim actions.*shape \(7,\)"):
        gym.make(LATENT, lam=lam_dir, decoder=saved_decoder(tmp_path / "d14", action_dim=14), obs_type="state")


def test_vector_env_decodes_all_sub_envs_in_one_batch(lam_dir, tmp_path):
    envs = make_latent_vec_env(TASK, 2, lam=lam_dir, decoder=saved_decoder(tmp_path / "d"), obs_type="state", image_size=32)
    assert envs.single_action_space.shape == (4,) and envs.action_space.shape == (2, 4)
    envs.reset(seed=0)
    _, _, _, _, infos = envs.step(envs.action_space.sample())
    assert infos["physical_action"].shape == (2, 7)
    envs.close()


def test_aloha_ids_decode_into_the_true_joint_bounds(lam_dir, tmp_path):
    env = gym.make(
        "latent_gym/Latent-AlohaTransferCube-v0",
        lam=lam_dir,
        decoder=saved_decoder(tmp_path / "d", action_dim=14),
        obs_type="state",
        image_size=32,
    )
    physical = env.unwrapped.action_space
    env.reset(seed=0)
    for latent in (-np.ones(4, np.float32), np.ones(4, np.float32)):
        _, _, _, _, info = env.step(latent)
        assert physical.contains(info["physical_action"])
    env.close()


def saved_basis(path, latent_dim=4, components=2) -> str:
    from latent_gym.decoders import fit_latent_basis

    rng = np.random.default_rng(1)
    units = np.clip(rng.normal(0, 0.3, (200, components)) @ rng.normal(size=(components, latent_dim)), -1, 1)
    return str(fit_latent_basis(units, components=components).save(path))


def test_make_with_a_basis_and_a_hold_acts_in_the_basis_box_for_k_steps(lam_dir, tmp_path):
    register_latent_envs()
    decoder, basis = saved_decoder(tmp_path / "d"), saved_basis(tmp_path / "basis")
    env = gym.make(LATENT, lam=lam_dir, decoder=decoder, basis=basis, hold_steps=3, obs_type="state")
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    env.reset(seed=0)
    held, truncated = [], False
    while not truncated:
        _, _, _, truncated, info = env.step(env.action_space.sample())
        held.append(info["held_steps"])
    # the task's own time limit, 250 env steps, ends the last hold at once
    assert held == [3] * 83 + [1] and gym.spec(TASK).max_episode_steps == 250
    env.close()
    with pytest.raises(ValueError, match="hold_steps must be an int >= 1"):
        gym.make(LATENT, lam=lam_dir, decoder=decoder, hold_steps=0, obs_type="state")


def test_vector_env_with_a_basis_and_a_hold(lam_dir, tmp_path):
    decoder, basis = saved_decoder(tmp_path / "d"), saved_basis(tmp_path / "basis")
    envs = make_latent_vec_env(TASK, 2, lam=lam_dir, decoder=decoder, basis=basis, hold_steps=2, obs_type="state")
    assert envs.single_action_space.shape == (2,)
    envs.reset(seed=0)
    _, _, _, _, infos = envs.step(envs.action_space.sample())
    assert infos["physical_action"].shape == (2, 7) and list(infos["held_steps"]) == [2, 2]
    envs.close()
    with pytest.raises(ValueError, match="reads o_t.*hold_steps=2"):
        make_latent_vec_env(TASK, 2, lam=lam_dir, decoder=saved_decoder(tmp_path / "o", condition_on_obs=True), hold_steps=2)
