import math

import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

from latent_gym.metrics import gain_aggregates, identical_frames, mse, mse_gain, ssim_and_mse_gains, ssim_gain, summarize_gains


def direct_ssim(x, y):
    return structural_similarity(
        x, y, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0, channel_axis=-1
    )


def direct_gains(obs, next_obs, pred):
    """The paper's formulas written out per sample with skimage and numpy."""
    o, o_next = obs / 255.0, next_obs / 255.0
    baseline_ssim = direct_ssim(o, o_next)
    ssim_value = (direct_ssim(o_next, pred) - baseline_ssim) / (1 - baseline_ssim)
    baseline_mse = np.mean((o - o_next) ** 2)
    mse_value = (baseline_mse - np.mean((o_next - pred) ** 2)) / baseline_mse
    return ssim_value, mse_value


@pytest.fixture
def triplet(rendered_frames, rng):
    obs, next_obs = rendered_frames[:-1], rendered_frames[1:]
    # A prediction halfway between copying o_t and the truth, plus noise.
    pred = np.clip(0.5 * (obs + next_obs) / 255.0 + rng.normal(0, 0.01, obs.shape), 0, 1)
    return obs, next_obs, pred


def test_gains_match_the_paper_formulas(triplet):
    obs, next_obs, pred = triplet
    expected = np.array([direct_gains(o, n, p) for o, n, p in zip(obs, next_obs, pred)])
    np.testing.assert_allclose(ssim_gain(obs, next_obs, pred), expected[:, 0], atol=1e-4)
    np.testing.assert_allclose(mse_gain(obs, next_obs, pred), expected[:, 1], atol=1e-9)


def test_perfect_prediction_gains_one_and_copying_gains_zero(triplet):
    obs, next_obs, _ = triplet
    np.testing.assert_allclose(ssim_gain(obs, next_obs, next_obs), 1.0, atol=1e-12)
    np.testing.assert_allclose(mse_gain(obs, next_obs, next_obs / 255.0), 1.0, atol=1e-12)
    np.testing.assert_allclose(ssim_gain(obs, next_obs, obs), 0.0, atol=1e-12)
    np.testing.assert_allclose(mse_gain(obs, next_obs, obs), 0.0, atol=1e-12)


def test_identical_frames_give_nan_and_are_counted(triplet):
    obs, next_obs, pred = triplet
    next_obs = next_obs.copy()
    next_obs[1] = obs[1]
    ssim_values = ssim_gain(obs, next_obs, pred)
    mse_values = mse_gain(obs, next_obs, pred)
    assert np.isnan(ssim_values[1]) and np.isnan(mse_values[1])
    assert np.isfinite(np.delete(ssim_values, 1)).all() and np.isfinite(np.delete(mse_values, 1)).all()
    assert identical_frames(obs, next_obs).tolist() == [i == 1 for i in range(len(obs))]

    summary = summarize_gains(mse_values)
    assert summary.excluded == 1 and summary.scored == len(obs) - 1
    assert summary.mean == pytest.approx(np.mean(np.delete(mse_values, 1)))


def test_summary_of_only_undefined_gains_is_nan_not_an_error():
    summary = summarize_gains([math.nan, math.nan])
    assert math.isnan(summary.mean) and summary.scored == 0 and summary.excluded == 2
    assert summary.as_dict()["excluded"] == 2


def test_summary_rejects_infinite_gains():
    with pytest.raises(ValueError, match="infinite"):
        summarize_gains([1.0, math.inf])


def test_torch_inputs_give_torch_gains(triplet):
    obs, next_obs, pred = (torch.from_numpy(array) for array in triplet)
    values = mse_gain(obs, next_obs, pred)
    assert isinstance(values, torch.Tensor)
    np.testing.assert_allclose(values.numpy(), mse_gain(*triplet), atol=1e-12)


def test_mse_is_on_the_unit_scale(rng):
    x = rng.integers(0, 256, (2, 12, 12, 3), dtype=np.uint8)
    np.testing.assert_allclose(mse(x, np.zeros_like(x)), np.mean((x / 255.0) ** 2, axis=(1, 2, 3)))


def test_shape_mismatch_is_reported(triplet):
    obs, next_obs, pred = triplet
    with pytest.raises(ValueError, match="same shape"):
        ssim_gain(obs, next_obs, pred[:, :-1])
    with pytest.raises(ValueError, match="same shape"):
        mse_gain(obs[:2], next_obs, pred)


def test_env_loop_gains_equal_the_public_functions(triplet):
    from latent_gym.metrics.gains import gains_of_unit_tensors

    obs, next_obs, pred = triplet
    obs, next_obs = obs.copy(), next_obs.copy()
    next_obs[1] = obs[1]  # one identical-frame transition

    def unit(images, scale):
        return torch.from_numpy(np.asarray(images, dtype=np.float64) / scale).permute(0, 3, 1, 2).contiguous()

    ssim_values, mse_values, _, _ = gains_of_unit_tensors(unit(obs, 255.0), unit(next_obs, 255.0), unit(pred, 1.0))
    np.testing.assert_allclose(ssim_values.numpy(), ssim_gain(obs, next_obs, pred), rtol=0, atol=1e-12)
    np.testing.assert_allclose(mse_values.numpy(), mse_gain(obs, next_obs, pred), rtol=0, atol=1e-12)
    ssim_values, mse_values = ssim_values.numpy(), mse_values.numpy()
    assert np.isnan(ssim_values[1]) and np.isnan(mse_values[1]) and np.isfinite(ssim_values[[0, 2]]).all()


def test_copy_errors_are_the_formulas_denominators(triplet):
    obs, next_obs, pred = triplet
    gains = ssim_and_mse_gains(obs, next_obs, pred)
    o, o_next = obs / 255.0, next_obs / 255.0
    np.testing.assert_allclose(gains.mse_copy_error, np.mean((o - o_next) ** 2, axis=(1, 2, 3)), rtol=1e-12)
    np.testing.assert_allclose(gains.ssim_copy_error, [1 - direct_ssim(a, b) for a, b in zip(o, o_next)], atol=1e-4)
    np.testing.assert_allclose(gains.ssim_gain, ssim_gain(obs, next_obs, pred), rtol=0, atol=0)


def test_pooled_gain_is_summed_numerators_over_summed_denominators(triplet):
    obs, next_obs, pred = triplet
    next_obs = next_obs.copy()
    next_obs[1] = obs[1]  # identical: excluded from every aggregate, pooled included
    gains = ssim_and_mse_gains(obs, next_obs, pred)
    keep = np.arange(len(obs)) != 1
    o, o_next = obs[keep] / 255.0, next_obs[keep] / 255.0
    baseline = np.mean((o - o_next) ** 2, axis=(1, 2, 3))
    predicted = np.mean((o_next - pred[keep]) ** 2, axis=(1, 2, 3))
    summary = summarize_gains(gains.mse_gain, gains.mse_copy_error)
    assert summary.pooled == pytest.approx((baseline - predicted).sum() / baseline.sum(), rel=1e-12)
    assert summary.median == pytest.approx(np.median(gains.mse_gain[keep]))
    assert summary.scored == len(obs) - 1 and summary.excluded == 1
    assert math.isnan(summarize_gains(gains.mse_gain).pooled), "no denominators given: no pooled gain"
    aggregates = gain_aggregates(gains)
    assert aggregates["mse_gain"] == summary.pooled and aggregates["mse_gain_mean"] == summary.mean
    assert aggregates["ssim_gain"] == summarize_gains(gains.ssim_gain, gains.ssim_copy_error).pooled
    assert (aggregates["scored"], aggregates["excluded"]) == (len(obs) - 1, 1)


def test_a_near_static_pair_wrecks_the_per_pair_mean_but_not_the_pooled_gain(rng):
    """Issue 9: one pixel one grey level off gives a copy-baseline MSE of ~1e-9; FDM noise of
    0.003 then gives that pair an MSE gain of about -7000."""
    size = 64
    moving_obs = rng.integers(0, 256, (8, size, size, 3), dtype=np.uint8)
    moving_next = np.clip(moving_obs.astype(int) + rng.integers(-40, 41, moving_obs.shape), 0, 255).astype(np.uint8)
    # A good prediction of the moving pairs: 90% of the way from o_t to o_t+1.
    moving_pred = (0.1 * moving_obs + 0.9 * moving_next) / 255.0
    static_obs = np.full((1, size, size, 3), 120, np.uint8)
    static_next = static_obs.copy()
    static_next[0, 10, 10, 0] += 1  # one pixel, one grey level
    static_pred = np.clip(static_next / 255.0 + rng.normal(0, 0.003, static_next.shape), 0, 1)
    obs = np.concatenate([moving_obs, static_obs])
    next_obs = np.concatenate([moving_next, static_next])
    pred = np.concatenate([moving_pred, static_pred])

    gains = ssim_and_mse_gains(obs, next_obs, pred)
    assert gains.mse_copy_error[-1] == pytest.approx((1 / 255) ** 2 / (size * size * 3))  # ~1.3e-9
    assert gains.mse_gain[-1] < -5000
    moving_only = summarize_gains(gains.mse_gain[:-1], gains.mse_copy_error[:-1])
    summary = summarize_gains(gains.mse_gain, gains.mse_copy_error)
    assert summary.mean < -500, "the one near-static pair swamps the per-pair mean"
    assert summary.pooled == pytest.approx(moving_only.pooled, abs=1e-3), "the pooled gain stays sane"
    assert 0.9 < summary.pooled <= 1.0
    assert 0.9 < summary.median <= 1.0
    ssim_summary = summarize_gains(gains.ssim_gain, gains.ssim_copy_error)
    assert ssim_summary.mean < -100 and ssim_summary.pooled > 0.9, "the same holds for the SSIM gain"


def test_pooled_gain_interval_narrows_as_the_sampled_share_grows():
    from latent_gym.metrics.gains import pooled_gain_interval

    rng = np.random.default_rng(0)
    gains, copy_errors = rng.normal(0.3, 0.2, 200), rng.uniform(0.01, 0.1, 200)
    pooled = (gains * copy_errors).sum() / copy_errors.sum()
    widths = []
    for fraction in (0.1, 0.5, 1.0):
        low, high = pooled_gain_interval(gains, copy_errors, fraction)
        assert low <= pooled <= high
        widths.append(high - low)
    assert widths[0] > widths[1] > widths[2] == 0.0
    assert np.isnan(pooled_gain_interval([0.5], [0.1], 0.5)[0])
