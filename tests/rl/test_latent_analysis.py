"""latent_gym.rl.latent_analysis: spread of a latent set in the unit box, exploration steps, reach."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.stats import chi, norm

from latent_gym.decoders import DecoderConfig, LatentActionDecoder
from latent_gym.rl.latent_analysis import (
    bin_coverage,
    covariance_spectrum,
    effective_rank,
    latent_spread,
    nearest_distances,
    neighbour_spacing,
    participation_ratio,
    step_effect,
)

BOUNDS = (-np.ones(3), np.ones(3))


def identity(points):
    return points


class LinearDecoder:
    """decode(u) = u @ weights: a Decoder whose exploration effect is known in closed form."""

    condition_on_obs = False

    def __init__(self, weights):
        self.weights = np.asarray(weights, dtype=np.float32)
        self.latent_dim, self.action_dim = self.weights.shape

    def decode(self, unit_latents, frames=None):
        return np.clip(unit_latents, -1, 1) @ self.weights


def test_participation_ratio_and_effective_rank_of_known_spectra():
    assert participation_ratio([1, 1, 0, 0]) == pytest.approx(2.0)
    assert participation_ratio([4, 1]) == pytest.approx(25 / 17)
    assert participation_ratio([0, 0]) == 0.0
    assert effective_rank([1, 1, 1, 1]) == pytest.approx(4.0)
    assert effective_rank([3, 0, 0]) == pytest.approx(1.0)
    assert effective_rank([1, 1, 1, 0.1]) > participation_ratio([1, 1, 1, 0.1]) > 3  # the small direction weighs more


def test_spread_of_a_known_covariance():
    rng = np.random.default_rng(0)
    variances = np.array([0.16, 0.04, 0.01, 0.0025])
    points = rng.normal(0, np.sqrt(variances), (200_000, 4)) @ np.linalg.qr(rng.normal(size=(4, 4)))[0]  # rotated
    spread = latent_spread(points)
    np.testing.assert_allclose(spread.explained_variance, variances / variances.sum(), atol=0.005)
    assert spread.participation_ratio == pytest.approx(variances.sum() ** 2 / (variances**2).sum(), rel=0.02)
    # shares 0.75, 0.19, 0.05, 0.01 -> cumulative 0.75, 0.94, 0.99, 1
    assert [spread.components_for(fraction) for fraction in (0.7, 0.9, 0.98, 1.0)] == [1, 2, 3, 4]
    np.testing.assert_allclose(covariance_spectrum(points), variances, rtol=0.03)


def test_data_on_a_plane_uses_two_directions():
    rng = np.random.default_rng(1)
    plane = rng.uniform(-1, 1, (5000, 2)) @ rng.normal(size=(2, 8))
    spread = latent_spread(np.clip(plane / np.abs(plane).max(), -1, 1))
    assert spread.participation_ratio <= 2.0 + 1e-9
    assert spread.effective_rank <= 2.0 + 1e-6
    assert spread.components_for(0.999) == 2
    with pytest.raises(ValueError, match="fraction"):
        spread.components_for(0.0)


def test_the_decoders_training_latents_fill_its_unit_box_exactly():
    rng = np.random.default_rng(2)
    latents = rng.normal(0.3, [0.01, 1.0, 5.0], (500, 3)).astype(np.float32)
    decoder = LatentActionDecoder(DecoderConfig(3, 2, hidden_sizes=(8,)))
    decoder.set_statistics(latents, rng.uniform(-1, 1, (500, 2)))
    spread = latent_spread(decoder.unit_from_latent(latents))
    np.testing.assert_allclose(spread.low, -1, atol=1e-5)
    np.testing.assert_allclose(spread.high, 1, atol=1e-5)  # min/max range: every dimension spans the box


def test_clipping_of_steps_from_near_the_edge():
    origins = np.full((2000, 3), 0.95)
    effect = step_effect(identity, origins, 0.1, 20, np.random.default_rng(3), *BOUNDS)
    expected = 1 - norm.cdf(0.05 / 0.1)  # P(0.95 + eps > 1)
    assert effect.input_clip_fraction == pytest.approx(expected, abs=0.005)
    assert effect.clipped_step_fraction == pytest.approx(1 - (1 - expected) ** 3, abs=0.005)
    assert effect.action_saturation_fraction == 0.0  # the identity never leaves the box it was clipped to
    assert np.all(effect.displacement <= 0.05 + 1e-6)  # clipped steps cannot pass the bound


def test_steps_from_the_centre_of_the_physical_box():
    sigma = 0.5
    effect = step_effect(identity, np.zeros((4000, 3)), sigma, 8, np.random.default_rng(4), *BOUNDS)
    assert effect.input_clip_fraction == pytest.approx(2 * (1 - norm.cdf(1 / sigma)), abs=0.004)
    assert effect.participation_ratio == pytest.approx(3.0, rel=0.02)
    np.testing.assert_allclose(effect.sign_flip_fraction, 0.5, atol=0.01)  # from 0: any positive step flips
    assert np.median(effect.norms) == pytest.approx(sigma * chi.median(3), rel=0.03)  # clipping shortens few steps


def test_a_decoder_that_uses_one_direction_moves_one_action_dimension():
    weights = np.zeros((4, 3))
    weights[:, 1] = [0.2, 0.2, 0.2, 0.2]  # every latent dimension drives dy alone
    decoder = LinearDecoder(weights)
    sigma = 0.05
    effect = step_effect(decoder.decode, np.zeros((2000, 4)), sigma, 4, np.random.default_rng(5), *BOUNDS)
    np.testing.assert_allclose(effect.per_dim_rms, [0, sigma * 0.4, 0], atol=0.001)  # std of 0.2 * sum of 4 N(0, sigma^2)
    assert effect.participation_ratio == pytest.approx(1.0)


def test_a_decoder_past_the_physical_bounds_saturates():
    decoder = LinearDecoder(np.eye(2) * 10)
    effect = step_effect(decoder.decode, np.zeros((1000, 2)), 0.2, 4, np.random.default_rng(6), -np.ones(2), np.ones(2))
    assert effect.action_saturation_fraction == pytest.approx(2 * (1 - norm.cdf(0.1 / 0.2)), abs=0.01)  # |10 eps| > 1
    assert np.all(np.abs(effect.displacement) <= 1.0)  # actions are clipped to the bounds before differencing


def test_a_real_decoder_through_step_effect():
    torch.manual_seed(0)
    decoder = LatentActionDecoder(DecoderConfig(5, 7, hidden_sizes=(16,))).eval()
    rng = np.random.default_rng(7)
    decoder.set_statistics(rng.normal(0, 1, (100, 5)), rng.uniform(-1, 1, (100, 7)))
    units = rng.uniform(-0.5, 0.5, (50, 5)).astype(np.float32)
    small = step_effect(decoder.decode, units, 1e-4, 4, rng, -np.ones(7), np.ones(7))
    large = step_effect(decoder.decode, units, 0.5, 4, rng, -np.ones(7), np.ones(7))
    assert small.displacement.shape == (200, 7)
    assert np.median(small.norms) < 0.01 * np.median(large.norms)


def test_step_effect_rejects_bad_settings():
    with pytest.raises(ValueError, match="sigma"):
        step_effect(identity, np.zeros((2, 3)), 0.0, 1, np.random.default_rng(0), *BOUNDS)
    with pytest.raises(ValueError, match="samples"):
        step_effect(identity, np.zeros((2, 3)), 0.1, 0, np.random.default_rng(0), *BOUNDS)


def test_bin_coverage_of_half_an_interval():
    column = np.linspace(-1, 0, 1000)
    actions = np.stack([column, np.full(1000, 1.0), np.linspace(-3, 3, 1000)], axis=1)
    coverage = bin_coverage(actions, -np.ones(3), np.ones(3), bins=10)
    np.testing.assert_allclose(
        coverage, [0.6, 0.1, 1.0]
    )  # [-1, 0] touches 6 of 10 bins (0 opens the 6th); 1.0 the last; outside ignored
    np.testing.assert_allclose(bin_coverage(actions[:, :1], -1.0, -0.5, bins=5), [1.0])
    with pytest.raises(ValueError, match="high > low"):
        bin_coverage(actions, np.ones(3), np.ones(3))


def test_nearest_distances_and_the_datas_own_spacing():
    points = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(nearest_distances(np.array([[0.0, 2.0], [0.9, 0.0]]), points), [2.0, 0.1])
    np.testing.assert_allclose(neighbour_spacing(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.5]])), [3.0, 0.5, 0.5])
