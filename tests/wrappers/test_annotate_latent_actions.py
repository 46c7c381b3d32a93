import cv2
import gymnasium as gym
import numpy as np
import pytest

from fakes import FakeLAM, PatchEnv, replay_as_sub_env, run_vector
from latent_gym.wrappers import vector
from latent_gym.wrappers.annotate_latent_actions import AnnotateLatentActions


def resized(frame, size=16):
    return cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)


def test_latent_action_is_the_idm_of_the_resized_frame_pair(fake_lam):
    env = AnnotateLatentActions(PatchEnv(), fake_lam)
    obs, _ = env.reset(seed=0)
    next_obs, *_, info = env.step(np.array([1.0, 0.5], np.float32))
    expected = FakeLAM().encode(resized(obs["pixels"])[None], resized(next_obs["pixels"])[None])[0]
    assert info["latent_action"].shape == (FakeLAM.latent_dim,) and info["latent_action"].dtype == np.float32
    np.testing.assert_array_equal(info["latent_action"], expected)
    assert fake_lam.encode_batches == [1]


@pytest.mark.parametrize("obs_mode, kwargs", [("image", {}), ("state", {"render_mode": "rgb_array"})])
def test_frames_come_from_an_image_observation_or_render(fake_lam, obs_mode, kwargs):
    reference = AnnotateLatentActions(PatchEnv(), FakeLAM())
    reference.reset(seed=0)
    *_, expected = reference.step(np.array([0.5, 1.0], np.float32))
    env = AnnotateLatentActions(PatchEnv(obs_mode=obs_mode, **kwargs), fake_lam)
    env.reset(seed=0)
    *_, info = env.step(np.array([0.5, 1.0], np.float32))
    assert np.abs(expected["latent_action"]).sum() > 0
    np.testing.assert_array_equal(info["latent_action"], expected["latent_action"])


def test_a_named_camera_is_read(fake_lam):
    latents = {}
    for camera in ("front", "side"):
        env = AnnotateLatentActions(PatchEnv(obs_mode="cameras"), fake_lam, camera=camera)
        env.reset(seed=0)
        *_, info = env.step(np.array([0.5, 1.0], np.float32))
        latents[camera] = info["latent_action"]
    # The side camera is the front one mirrored left-right: the column part flips sign.
    assert latents["front"][0] > 0
    np.testing.assert_allclose(latents["side"][:3], -latents["front"][:3], atol=1e-6)
    np.testing.assert_allclose(latents["side"][3:], latents["front"][3:], atol=1e-6)


def test_bad_envs_and_lams_are_reported(fake_lam):
    with pytest.raises(ValueError, match="gives no pixels"):
        AnnotateLatentActions(PatchEnv(obs_mode="state"), fake_lam)
    with pytest.raises(ValueError, match="several cameras"):
        AnnotateLatentActions(PatchEnv(obs_mode="cameras"), fake_lam)
    with pytest.raises(ValueError, match="camera 'top' is not among"):
        AnnotateLatentActions(PatchEnv(obs_mode="cameras"), fake_lam, camera="top")
    with pytest.raises(TypeError, match="needs a latent action model"):
        AnnotateLatentActions(PatchEnv(), object())
    env = AnnotateLatentActions(PatchEnv(), fake_lam)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, np.float32))


@pytest.mark.parametrize("bad_output, message", [("shape", "expected \\(1, 6\\)"), ("nan", "NaN")])
def test_a_lam_returning_bad_latents_is_reported(fake_lam, bad_output, message):
    original = fake_lam.encode

    def broken_encode(obs, next_obs):
        z = original(obs, next_obs)
        return z[:, :3] if bad_output == "shape" else np.full_like(z, np.nan)

    fake_lam.encode = broken_encode
    env = AnnotateLatentActions(PatchEnv(), fake_lam)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(np.ones(2, np.float32))


@pytest.mark.parametrize("vector_class", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_env_batches_the_idm_and_skips_reset_steps(vector_class):
    num_envs, episode_length, steps = 3, 4, 11
    lam = FakeLAM()
    wrapped, actions, infos = run_vector(
        lambda envs: vector.AnnotateLatentActions(envs, lam), vector_class, num_envs, episode_length, steps
    )
    assert isinstance(wrapped, vector.AnnotateLatentActions)
    reported = [info["latent_action"] for info in infos]
    # One IDM call per vector step, holding only the sub-envs that made a real transition.
    masks = np.array([info["_latent_action"] for info in infos])
    assert lam.encode_batches == [int(mask.sum()) for mask in masks if mask.any()]
    assert len(lam.encode_batches) == steps - int((~masks.any(axis=1)).sum())
    # Step episode_length + 1 (index 4) is every sub-env's reset: masked and zero.
    assert not masks[episode_length].any() and np.all(reported[episode_length] == 0)
    for index in range(num_envs):
        expected = replay_as_sub_env(AnnotateLatentActions(PatchEnv(episode_length), FakeLAM()), index, actions[:, index])
        for step, info in enumerate(expected):
            assert masks[step][index] == (info is not None)
            if info is not None:
                np.testing.assert_allclose(reported[step][index], info["latent_action"], atol=1e-6)


def test_vector_reset_mask_restarts_only_the_masked_sub_envs(fake_lam):
    envs = gym.vector.SyncVectorEnv([lambda: PatchEnv(10) for _ in range(2)], autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    wrapped = vector.AnnotateLatentActions(envs, fake_lam)
    wrapped.reset(seed=[0, 1])
    wrapped.step(np.ones((2, 2), np.float32))
    obs, _ = wrapped.reset(options={"reset_mask": np.array([True, False])})
    _, _, _, _, infos = wrapped.step(np.array([[0, 0], [1, 1]], np.float32))
    envs.close()
    # Sub-env 0 restarted and did not move: its pair is (reset frame, same frame).
    np.testing.assert_array_equal(infos["latent_action"][0], 0.0)
    # Sub-env 1 went on from its previous frame, exactly as a single env would.
    single = AnnotateLatentActions(PatchEnv(10), FakeLAM())
    single.reset(seed=1)
    single.step(np.ones(2, np.float32))
    *_, expected = single.step(np.ones(2, np.float32))
    np.testing.assert_array_equal(infos["latent_action"][1], expected["latent_action"])
    assert infos["_latent_action"].all()


def test_vector_env_frames_can_come_from_render():
    lam = FakeLAM()
    envs = gym.vector.SyncVectorEnv([lambda: PatchEnv(4, obs_mode="state", render_mode="rgb_array") for _ in range(2)])
    wrapped = vector.AnnotateLatentActions(envs, lam)
    assert wrapped.frame_source.kind == "render"
    wrapped.reset(seed=[0, 1])
    *_, infos = wrapped.step(np.ones((2, 2), np.float32))
    envs.close()
    pixel_env = AnnotateLatentActions(PatchEnv(4), FakeLAM())
    pixel_env.reset(seed=1)
    *_, expected = pixel_env.step(np.ones(2, np.float32))
    np.testing.assert_array_equal(infos["latent_action"][1], expected["latent_action"])


def test_a_frame_gone_black_is_warned_about_once_naming_the_env(fake_lam):
    from fakes import BLACKOUT_ENV_ID
    from latent_gym.wrappers._constant_frames import ConstantFrameWarning

    env = AnnotateLatentActions(gym.make(BLACKOUT_ENV_ID, black_after=2, episode_length=6), fake_lam)
    env.reset(seed=0)
    with pytest.warns(ConstantFrameWarning, match=f"AnnotateLatentActions: env {BLACKOUT_ENV_ID} .*constant frame") as caught:
        for _ in range(6):
            env.step(np.full(2, 0.5, np.float32))
    assert sum(issubclass(warning.category, ConstantFrameWarning) for warning in caught) == 1


def test_a_sub_env_gone_black_is_warned_about_naming_it(fake_lam):
    from fakes import BlackoutPatchEnv
    from latent_gym.wrappers._constant_frames import ConstantFrameWarning

    envs = gym.vector.SyncVectorEnv(
        [lambda: PatchEnv(episode_length=6), lambda: BlackoutPatchEnv(black_after=3, episode_length=6)]
    )
    try:
        env = vector.AnnotateLatentActions(envs, fake_lam)
        env.reset(seed=0)
        env.step(np.full((2, 2), 0.5, np.float32))
        with pytest.warns(
            ConstantFrameWarning, match=r"vector.AnnotateLatentActions: env SyncVectorEnv of PatchEnv \(sub-env 1\)"
        ):
            env.step(np.full((2, 2), 0.5, np.float32))
            env.step(np.full((2, 2), 0.5, np.float32))
    finally:
        envs.close()
