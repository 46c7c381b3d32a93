"""Encoding (IDM latent, action) pairs and fitting decoders on them."""

import numpy as np
import pytest

from fakes import patch_episodes
from latent_gym.decoders import (
    DecoderConfig,
    FitConfig,
    LatentActionDecoder,
    LatentActionPairs,
    encode_episode_pairs,
    fit_decoder,
    split_by_episode,
)


def test_pairs_are_encoded_in_batches_at_the_lam_image_size(episodes, fake_lam):
    pairs = encode_episode_pairs(fake_lam, episodes[:3], batch_size=5, frame_size=16, progress=False)
    assert pairs.latents.shape == (36, fake_lam.latent_dim) and pairs.actions.shape == (36, 2)
    assert pairs.frames.shape == (36, 16, 16, 3) and pairs.frames.dtype == np.uint8
    np.testing.assert_array_equal(pairs.episode, np.repeat([0, 1, 2], 12))
    assert max(fake_lam.encode_batches) == 5 and sum(fake_lam.encode_batches) == 36  # 20x20 frames resized to 16


def test_misaligned_episodes_are_named(fake_lam):
    episode = patch_episodes(1)[0]
    with pytest.raises(ValueError, match="episode 0: 13 frames for 11 actions"):
        encode_episode_pairs(fake_lam, [{**episode, "actions": episode["actions"][:-1]}], progress=False)
    with pytest.raises(ValueError, match="dataset is empty"):
        encode_episode_pairs(fake_lam, [], progress=False)


def test_split_holds_out_whole_episodes(episodes, fake_lam):
    pairs = encode_episode_pairs(fake_lam, episodes, progress=False)
    train, val = split_by_episode(pairs, 0.25, seed=0)
    assert len(np.unique(val.episode)) == 5 and len(train) + len(val) == len(pairs)
    assert not set(train.episode) & set(val.episode)
    _, other_val = split_by_episode(pairs, 0.25, seed=1)
    assert set(other_val.episode) != set(val.episode)


@pytest.mark.parametrize("kind, condition_on_obs", [("linear", False), ("mlp", False), ("mlp", True)])
def test_decoders_recover_actions_from_latents_far_better_than_the_mean(episodes, fake_lam, kind, condition_on_obs):
    pairs = encode_episode_pairs(fake_lam, episodes, frame_size=16 if condition_on_obs else None, progress=False)
    train, val = split_by_episode(pairs, 0.2, seed=0)
    config = DecoderConfig(
        fake_lam.latent_dim,
        2,
        kind=kind,
        hidden_sizes=(32, 32),
        condition_on_obs=condition_on_obs,
        obs_image_size=16,
        obs_feature_dim=8,
    )
    decoder, report = fit_decoder(config, train, val, FitConfig(steps=300, batch_size=64, lr=3e-3), progress=False)
    assert report["val"]["pairs"] == len(val) and len(report["val"]["mse_per_dim"]) == 2
    # The patch moves by 3 px per unit action: the fake IDM's latents carry the action.
    assert report["val"]["mse"] < 0.2 * report["val_mean_action_mse"], report
    np.testing.assert_allclose(np.mean(report["val"]["mse_per_dim"]), report["val"]["mse"], rtol=1e-6)


def test_unit_box_maps_onto_the_training_latent_range(episodes, fake_lam):
    pairs = encode_episode_pairs(fake_lam, episodes, progress=False)
    decoder, _ = fit_decoder(
        DecoderConfig(fake_lam.latent_dim, 2, kind="linear"), pairs, None, FitConfig(steps=5), progress=False
    )
    np.testing.assert_allclose(decoder.latent_low.numpy(), pairs.latents.min(0), rtol=1e-6)
    np.testing.assert_allclose(decoder.latent_high.numpy(), pairs.latents.max(0), rtol=1e-6)
    np.testing.assert_allclose(
        decoder.decode(-np.ones(fake_lam.latent_dim)), decoder.decode_latent(pairs.latents.min(0)), atol=1e-5
    )


def test_fitting_rejects_mismatched_pairs(episodes, fake_lam):
    pairs = encode_episode_pairs(fake_lam, episodes[:2], progress=False)
    with pytest.raises(ValueError, match=r"latent_dim is 5.*6 dims"):
        fit_decoder(DecoderConfig(5, 2), pairs, progress=False)
    with pytest.raises(ValueError, match="needs pairs with frames"):
        fit_decoder(DecoderConfig(6, 2, condition_on_obs=True), pairs, progress=False)
    with pytest.raises(ValueError, match="misaligned"):
        LatentActionPairs(pairs.latents, pairs.actions[:-1], pairs.episode)
    with pytest.raises(ValueError, match="latents contain NaN"):
        LatentActionPairs(np.full_like(pairs.latents, np.nan), pairs.actions, pairs.episode)


def test_decode_validates_latents_and_frames():
    decoder = LatentActionDecoder(DecoderConfig(3, 2, condition_on_obs=True, obs_image_size=16))
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(B, 3\), got shape \(4,\)"):
        decoder.decode(np.zeros(4), np.zeros((16, 16, 3), np.uint8))
    with pytest.raises(ValueError, match="must be finite"):
        decoder.decode([0.0, np.inf, 0.0], np.zeros((16, 16, 3), np.uint8))
    with pytest.raises(ValueError, match="pass the current frames"):
        decoder.decode(np.zeros(3))
    with pytest.raises(ValueError, match="got 2 latent actions but 1 frames"):
        decoder.decode(np.zeros((2, 3)), np.zeros((1, 16, 16, 3), np.uint8))


def test_early_stopping_keeps_the_best_step_on_set_aside_training_episodes(episodes, fake_lam):
    from latent_gym.decoders import action_errors

    pairs = encode_episode_pairs(fake_lam, episodes, progress=False)
    train, val = split_by_episode(pairs, 0.2, seed=0)
    fit = FitConfig(steps=120, eval_every=20, batch_size=32, early_stopping_fraction=0.25)
    decoder, report = fit_decoder(DecoderConfig(fake_lam.latent_dim, 2, hidden_sizes=(32,)), train, val, fit, progress=False)
    _, set_aside = split_by_episode(train, 0.25, fit.seed + 1)
    stopping = report["early_stopping"]
    assert stopping["pairs"] == len(set_aside) and not set(set_aside.episode) & set(val.episode)
    assert stopping["best_step"] in range(20, 121, 20)
    assert action_errors(decoder, set_aside)["mse"] == pytest.approx(stopping["mse"], rel=1e-5)
    _, without = fit_decoder(
        DecoderConfig(fake_lam.latent_dim, 2), train, val, FitConfig(steps=5, early_stopping_fraction=0.0), progress=False
    )
    assert without["early_stopping"] is None


# Recorded from the pre-refactor fit (commit 47b3109, its own loop) on this machine: the loss of
# every optimizer step, and what early stopping and the held-out error reported.
DECODER_REFERENCE = {
    "steps": [1.2544891834259033, 1.0527628660202026, 0.8673443794250488, 0.7453661561012268,
              1.0702465772628784, 0.7464853525161743, 0.9344791173934937, 0.7592889666557312],
    "early_stopping": {"best_step": 8, "mse": 0.07497546076774597, "pairs": 48},
    "val_mse": 0.09015011787414551,
}  # fmt: skip


def test_the_shared_loop_leaves_a_fixed_seed_fit_unchanged(episodes, fake_lam, monkeypatch):
    """An o_t-conditioned decoder with early stopping fits to the very losses of the pre-refactor
    fit (reference recorded from commit 47b3109 on this machine)."""
    from fakes.losses import record_losses

    pairs = encode_episode_pairs(fake_lam, episodes, frame_size=16, progress=False)
    train, val = split_by_episode(pairs, 0.2, seed=0)
    config = DecoderConfig(
        fake_lam.latent_dim, 2, hidden_sizes=(16,), condition_on_obs=True, obs_image_size=16, obs_feature_dim=8
    )
    losses = record_losses(monkeypatch)
    fit = FitConfig(steps=8, batch_size=16, eval_every=3, early_stopping_fraction=0.25)
    _, report = fit_decoder(config, train, val, fit, progress=False)
    observed = {"steps": losses, "early_stopping": report["early_stopping"], "val_mse": report["val"]["mse"]}
    assert observed == DECODER_REFERENCE
