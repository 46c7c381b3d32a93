"""LatentActionSpace and its vector version against a tiny fake pixel env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from fakes import PatchEnv
from latent_gym.decoders import DecoderConfig, LatentActionDecoder
from latent_gym.wrappers import vector
from latent_gym.wrappers.latent_action_space import LatentActionSpace

LATENT_DIM, ACTION_DIM = 4, 2


class SpyActions(gym.Wrapper):
    """Remembers the last physical action the wrapped env received."""

    def step(self, action):
        assert self.env.action_space.contains(np.asarray(action, np.float32)), action
        self.last_action = np.asarray(action)
        return self.env.step(action)


def spied_patch_env(obs_mode: str = "pixels", render_mode: str | None = None, episode_length: int = 5) -> gym.Env:
    """The 20x20 patch env of the wrapper tests, with its received actions recorded."""
    return SpyActions(PatchEnv(episode_length=episode_length, obs_mode=obs_mode, render_mode=render_mode))


def make_decoder(condition_on_obs: bool = False, seed: int = 0) -> LatentActionDecoder:
    import torch

    torch.manual_seed(seed)
    config = DecoderConfig(
        LATENT_DIM,
        ACTION_DIM,
        kind="mlp",
        hidden_sizes=(16,),
        condition_on_obs=condition_on_obs,
        obs_image_size=16,
        obs_feature_dim=8,
    )
    decoder = LatentActionDecoder(config)
    rng = np.random.default_rng(seed)
    decoder.set_statistics(rng.normal(1.0, 3.0, (200, LATENT_DIM)), rng.normal(0.0, 2.0, (200, ACTION_DIM)))
    return decoder.eval()


def test_action_space_is_the_unit_box_of_the_latent_dim():
    env = LatentActionSpace(spied_patch_env(), make_decoder())
    assert env.action_space == spaces.Box(-1.0, 1.0, (LATENT_DIM,), np.float32)
    assert env.physical_action_space == env.env.action_space


def test_step_sends_the_decoded_action_of_the_rescaled_latent():
    decoder = make_decoder()
    env = LatentActionSpace(spied_patch_env(), decoder)
    env.reset(seed=0)
    unit = np.array([-1.0, 1.0, 0.0, 0.5], np.float32)
    _, _, _, _, info = env.step(unit)
    low, high = decoder.latent_low.numpy(), decoder.latent_high.numpy()
    expected = np.clip(decoder.decode_latent(low + (unit + 1.0) / 2.0 * (high - low)), -1.0, 1.0)
    np.testing.assert_allclose(env.env.last_action, expected, atol=1e-6)
    np.testing.assert_allclose(info["physical_action"], expected, atol=1e-6)


def test_unit_box_ends_map_to_the_training_latent_range():
    import torch

    decoder = make_decoder()
    ends = decoder.latent_from_unit(torch.tensor([[-1.0] * LATENT_DIM, [1.0] * LATENT_DIM]))
    torch.testing.assert_close(ends[0], decoder.latent_low)
    torch.testing.assert_close(ends[1], decoder.latent_high)


def test_latent_actions_outside_the_box_are_clipped_and_physical_actions_kept_in_bounds():
    env = LatentActionSpace(spied_patch_env(), make_decoder())
    env.reset(seed=0)
    np.testing.assert_allclose(env.physical_action(np.full(LATENT_DIM, 5.0)), env.physical_action(np.ones(LATENT_DIM)))
    for _ in range(3):
        physical = env.physical_action(env.action_space.sample())
        assert np.all(np.abs(physical) <= 1.0) and physical.dtype == np.float32


@pytest.mark.parametrize(
    "bad, message",
    [(np.zeros(LATENT_DIM + 1), "shape"), (np.zeros((1, LATENT_DIM)), "shape"), ([0.0, np.nan, 0.0, 0.0], "finite")],
)
def test_bad_latent_actions_raise_value_errors_naming_the_problem(bad, message):
    env = LatentActionSpace(spied_patch_env(), make_decoder())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(bad)


def test_decoder_with_the_wrong_action_dim_is_rejected():
    config = DecoderConfig(LATENT_DIM, ACTION_DIM + 5, kind="linear")
    with pytest.raises(ValueError, match=r"7-dim actions .* shape \(2,\)"):
        LatentActionSpace(spied_patch_env(), LatentActionDecoder(config))


def test_obs_conditioned_decoder_reads_the_current_frame():
    decoder = make_decoder(condition_on_obs=True)
    env = LatentActionSpace(spied_patch_env(), decoder)
    unit = np.zeros(LATENT_DIM, np.float32)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(env.physical_action(unit), np.clip(decoder.decode(unit, obs["pixels"]), -1, 1), atol=1e-6)
    other, _ = env.reset(seed=1)
    assert not np.array_equal(obs["pixels"], other["pixels"])
    assert not np.allclose(decoder.decode(unit, obs["pixels"]), decoder.decode(unit, other["pixels"]))


def test_obs_conditioned_decoder_reads_the_chosen_camera():
    decoder = make_decoder(condition_on_obs=True)
    env = LatentActionSpace(spied_patch_env(obs_mode="cameras"), decoder, camera="side")
    obs, _ = env.reset(seed=0)
    unit = np.zeros(LATENT_DIM, np.float32)
    np.testing.assert_allclose(env.physical_action(unit), np.clip(decoder.decode(unit, obs["pixels"]["side"]), -1, 1), atol=1e-6)
    with pytest.raises(ValueError, match="camera 'top' is not among the observed cameras"):
        LatentActionSpace(spied_patch_env(obs_mode="cameras"), decoder, camera="top")


def test_obs_conditioned_decoder_falls_back_to_render_and_says_when_it_cannot():
    decoder = make_decoder(condition_on_obs=True)
    rendered = LatentActionSpace(spied_patch_env(obs_mode="state", render_mode="rgb_array"), decoder)
    rendered.reset(seed=0)
    expected = np.clip(decoder.decode(np.zeros(LATENT_DIM), rendered.render()), -1, 1)
    _, _, _, _, info = rendered.step(np.zeros(LATENT_DIM, np.float32))
    np.testing.assert_allclose(info["physical_action"], expected, atol=1e-6)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        LatentActionSpace(spied_patch_env(obs_mode="state"), decoder)
    LatentActionSpace(spied_patch_env(obs_mode="state"), make_decoder())  # decoders without o_t need no frames


def test_stable_baselines3_and_gymnasium_env_checkers_pass():
    from gymnasium.utils.env_checker import check_env as gymnasium_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(LatentActionSpace(spied_patch_env(), make_decoder(condition_on_obs=True)), warn=True)
    gymnasium_check_env(LatentActionSpace(spied_patch_env(obs_mode="state"), make_decoder()), skip_render_check=True)


@pytest.mark.parametrize("condition_on_obs", [False, True])
def test_vector_variant_decodes_all_sub_envs_in_one_batch_like_the_single_wrapper(condition_on_obs):
    decoder = make_decoder(condition_on_obs=condition_on_obs)
    batched = vector.LatentActionSpace(gym.vector.SyncVectorEnv([spied_patch_env for _ in range(3)]), decoder)
    assert isinstance(batched, vector.LatentActionSpace)
    singles = [LatentActionSpace(spied_patch_env(), decoder) for _ in range(3)]
    assert batched.single_action_space == singles[0].action_space and batched.action_space.shape == (3, LATENT_DIM)
    batched.reset(seed=[0, 1, 2])
    for seed, single in enumerate(singles):
        single.reset(seed=seed)
    resetting = np.zeros(3, dtype=bool)
    for _ in range(12):  # runs past the 5-step time limit, through autoresets
        latents = batched.action_space.sample()
        _, _, terminated, truncated, infos = batched.step(latents)
        for index, (single, latent) in enumerate(zip(singles, latents)):
            if resetting[index]:  # NEXT_STEP autoreset: the batched env ignores this action
                single.reset()
                continue
            np.testing.assert_allclose(infos["physical_action"][index], single.physical_action(latent), atol=1e-5)
            single.step(latent)
        resetting = terminated | truncated
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        batched.step(np.zeros((2, LATENT_DIM), np.float32))
    batched.close()


def test_per_sub_env_wrappers_work_in_an_async_vector_env():
    decoder = make_decoder()
    envs = gym.vector.AsyncVectorEnv([lambda: LatentActionSpace(spied_patch_env(), decoder) for _ in range(2)])
    try:
        envs.reset(seed=0)
        _, _, _, _, infos = envs.step(envs.action_space.sample())
        assert infos["physical_action"].shape == (2, ACTION_DIM)
    finally:
        envs.close()


@pytest.mark.parametrize("name", ["AnnotateLatentActions", "ScoreLatentActions", "LatentActionSpace"])
def test_single_env_wrappers_name_their_vector_versions(name):
    from fakes import FakeLAM
    from latent_gym import wrappers

    envs = gym.vector.SyncVectorEnv([spied_patch_env for _ in range(2)])
    argument = make_decoder() if name == "LatentActionSpace" else FakeLAM()
    with pytest.raises(TypeError, match=rf"latent_gym.wrappers.vector.{name}"):
        getattr(wrappers, name)(envs, argument)
    wrapped = getattr(wrappers.vector, name)(envs, argument)
    assert isinstance(wrapped, gym.vector.VectorWrapper) and isinstance(wrapped, getattr(wrappers.vector, name))
    envs.close()


# ------------------------------------------------------------------------------ through a LatentBasis
def fitted_basis(components: int = 2, seed: int = 0):
    """A LatentBasis of unit-box latents that vary along ``components`` directions of the 4-D box."""
    from latent_gym.decoders import fit_latent_basis

    rng = np.random.default_rng(seed)
    directions = np.linalg.qr(rng.normal(size=(LATENT_DIM, LATENT_DIM)))[0][:, :components]
    units = np.clip(0.1 + rng.normal(0, 0.3, (500, components)) @ directions.T, -1, 1)
    return fit_latent_basis(units, components=components)


@pytest.mark.parametrize("condition_on_obs", [False, True])
def test_a_basis_makes_the_agent_act_in_its_box_and_the_zero_action_decodes_the_mean(condition_on_obs):
    decoder, basis = make_decoder(condition_on_obs=condition_on_obs), fitted_basis()
    env = LatentActionSpace(spied_patch_env(), decoder, basis=basis)
    assert env.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32) and env.basis is basis
    obs, _ = env.reset(seed=0)
    frames = obs["pixels"] if condition_on_obs else None
    obs, _, _, _, info = env.step(np.zeros(2, np.float32))
    np.testing.assert_allclose(info["physical_action"], np.clip(decoder.decode(basis.mean.numpy(), frames), -1, 1), atol=1e-6)
    action = np.array([0.5, -1.0], np.float32)
    expected = np.clip(decoder.decode(basis.unit_from_action(action), obs["pixels"] if condition_on_obs else None), -1, 1)
    np.testing.assert_allclose(env.physical_action(action), expected, atol=1e-6)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(LATENT_DIM, np.float32))  # a unit-box latent is not an action of the basis' box


def test_a_basis_of_another_latent_size_or_kind_is_refused(tmp_path):
    from latent_gym.decoders import fit_latent_basis

    other = fit_latent_basis(np.random.default_rng(0).normal(size=(50, LATENT_DIM + 1)), components=2)
    with pytest.raises(ValueError, match="5-dim unit box but the decoder reads 4-dim"):
        LatentActionSpace(spied_patch_env(), make_decoder(), basis=other)
    with pytest.raises(TypeError, match="LatentBasis or its checkpoint directory"):
        LatentActionSpace(spied_patch_env(), make_decoder(), basis=np.eye(LATENT_DIM))
    basis = fitted_basis()
    loaded = LatentActionSpace(spied_patch_env(), make_decoder(), basis=basis.save(tmp_path / "basis"))
    np.testing.assert_array_equal(loaded.basis.components.numpy(), basis.components.numpy())


def test_the_vector_variant_maps_and_decodes_all_sub_envs_through_the_basis_in_one_batch():
    decoder, basis = make_decoder(), fitted_basis()
    calls = []
    decode = decoder.decode
    decoder.decode = lambda units, frames=None: calls.append(np.shape(units)) or decode(units, frames)
    batched = vector.LatentActionSpace(gym.vector.SyncVectorEnv([spied_patch_env for _ in range(3)]), decoder, basis=basis)
    assert batched.single_action_space.shape == (2,) and batched.action_space.shape == (3, 2)
    batched.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (3, 2)).astype(np.float32)
    calls.clear()
    _, _, _, _, infos = batched.step(actions)
    assert calls == [(3, LATENT_DIM)]  # one decoder call for all sub-envs, in the unit box
    np.testing.assert_allclose(infos["physical_action"], np.clip(decode(basis.unit_from_action(actions)), -1, 1), atol=1e-6)
    batched.close()
