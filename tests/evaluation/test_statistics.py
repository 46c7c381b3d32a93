"""latent_gym.evaluation.statistics against scipy and direct enumeration, on fixed data."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from latent_gym.evaluation.results import wilson_interval
from latent_gym.evaluation.statistics import (
    AGREES,
    CANNOT_SAY,
    DISAGREES,
    cluster_bootstrap,
    detectable_difference,
    effect_size_needed,
    paired_comparison,
    pooled_success,
    rank_agreement,
    smallest_sign_flip_p,
)
from latent_gym.metrics.correlation import spearman

# Committed ALOHA per-seed figures (50 episodes per seed): DAP 12 / 26 / 14 %, scratch 8 / 6 / 8 %.
DAP = {0: (6, 50), 1: (13, 50), 2: (7, 50)}
SCRATCH = {0: (4, 50), 1: (3, 50), 2: (4, 50)}


@pytest.mark.parametrize("successes, n", [(0, 10), (3, 10), (10, 10), (26, 150), (1, 50)])
def test_wilson_matches_scipy_binomtest(successes, n):
    ci = stats.binomtest(successes, n).proportion_ci(method="wilson")
    assert wilson_interval(successes, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_per_unit_wilson_is_one_units_episodes():
    pooled = pooled_success(DAP)
    for (s, n), (low, high) in zip(DAP.values(), pooled.unit_wilson):
        ci = stats.binomtest(s, n).proportion_ci(method="wilson")
        assert (low, high) == pytest.approx((ci.low, ci.high))


def test_one_level_bootstrap_is_scipys():
    s = np.array([1, 3, 2, 5, 4, 0])
    n = np.full(6, 10)
    ours = cluster_bootstrap(s, n, resample_episodes=False, resamples=999, seed=3)
    theirs = stats.bootstrap((s / n,), np.mean, method="percentile", n_resamples=999, rng=3, vectorized=True)
    np.testing.assert_allclose(ours, theirs.bootstrap_distribution)
    ci = theirs.confidence_interval
    np.testing.assert_allclose(np.percentile(ours, [2.5, 97.5]), [ci.low, ci.high])


def test_two_level_bootstrap_matches_direct_variance():
    # Var of the mean of k resampled unit rates: (between-unit var + mean within-unit binomial var) / k.
    s, n = np.array([6, 13, 7, 20]), np.array([50, 50, 40, 60])
    p = s / n
    draws = cluster_bootstrap(s, n, resamples=200_000, seed=1)
    expected = (p.var() + np.mean(p * (1 - p) / n)) / p.size
    assert draws.mean() == pytest.approx(p.mean(), abs=2e-3)
    assert draws.var() == pytest.approx(expected, rel=0.02)


def test_two_level_bootstrap_is_the_direct_loop():
    # The same draws made one resample at a time: units, then their episodes resampled as bools.
    s, n = np.array([2, 5, 1]), np.array([6, 8, 5])
    rng = np.random.default_rng(7)
    picks = rng.integers(0, 3, (20_000, 3))
    episodes = [np.r_[np.ones(si), np.zeros(ni - si)] for si, ni in zip(s, n)]
    direct = np.array([np.mean([rng.choice(episodes[i], n[i]).mean() for i in row]) for row in picks[:4000]])
    ours = cluster_bootstrap(s, n, resamples=20_000, seed=7)
    assert ours.mean() == pytest.approx(direct.mean(), abs=5e-3)
    assert ours.std() == pytest.approx(direct.std(), rel=0.05)


def test_pooled_success_counts_seed_spread():
    pooled = pooled_success(DAP)
    assert pooled.rate == pytest.approx((0.12 + 0.26 + 0.14) / 3)
    assert pooled.unit_rates == pytest.approx([0.12, 0.26, 0.14])
    assert pooled.n_units == 3 and pooled.labels == [0, 1, 2]
    old_low, old_high = wilson_interval(26, 150)  # episodes as independent draws
    assert pooled.high - pooled.low > old_high - old_low
    assert pooled.low < old_low and pooled.high > old_high
    # Seeds that agree give about the episode interval back; the same episodes split unevenly give a wider one.
    agreeing = pooled_success([(9, 50), (8, 50), (9, 50)])
    disagreeing = pooled_success([(1, 50), (24, 50), (1, 50)])
    assert disagreeing.high - disagreeing.low > 2 * (agreeing.high - agreeing.low)


def test_pooled_success_inputs_and_determinism():
    bools = [[True] * 6 + [False] * 44, [True] * 13 + [False] * 37, [True] * 7 + [False] * 43]
    assert pooled_success(bools) == pooled_success(list(DAP.values()))
    assert pooled_success(DAP, seed=5) == pooled_success(DAP, seed=5)
    assert "3 units" in pooled_success(DAP).text()
    with pytest.raises(ValueError, match="51"):
        pooled_success([(51, 50)])
    with pytest.raises(ValueError):
        pooled_success([])


def test_permutation_p_is_direct_enumeration():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0.2, 0.6, 9), rng.uniform(0.1, 0.5, 9)
    d = a - b
    flips = np.array(list(itertools.product([1, -1], repeat=d.size)))
    null = (flips * d).mean(axis=1)
    direct = np.mean(np.abs(null) >= abs(d.mean()) - 1e-12)
    assert paired_comparison(a, b, +1).p_value == pytest.approx(direct)


def test_paired_interval_is_scipys_paired_bootstrap():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0.2, 0.6, 8), rng.uniform(0.1, 0.5, 8)
    result = paired_comparison(a, b, +1, resamples=2000, seed=4)
    ci = stats.bootstrap((a - b,), np.mean, method="percentile", n_resamples=2000, rng=4).confidence_interval
    assert (result.low, result.high) == pytest.approx((ci.low, ci.high))


def _cells(effect: float, units: int = 10, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.2, 0.5, units)
    noise = rng.normal(0.0, 0.02, units)
    return list(base + effect + noise), list(base)


def test_verdicts_three_valued():
    a, b = _cells(0.15)
    agrees = paired_comparison(a, b, +1)
    assert agrees.verdict == AGREES and agrees.low > 0 and agrees.p_value <= 0.05
    assert agrees.text().startswith("agrees")
    assert paired_comparison(a, b, -1).verdict == DISAGREES
    assert paired_comparison(b, a, +1).verdict == DISAGREES
    assert paired_comparison(b, a, -1).verdict == AGREES
    a0, b0 = _cells(0.0)
    none = paired_comparison(a0, b0, +1)
    assert none.verdict == CANNOT_SAY
    assert "n = 10 units" in none.text()
    assert f"smallest detectable difference {100 * none.detectable:.1f} points" in none.text()


def test_detectable_difference_is_t_half_width():
    d = np.array([0.04, 0.20, 0.06])
    expected = stats.t.ppf(0.975, 2) * d.std(ddof=1) / math.sqrt(3)
    assert detectable_difference(d) == pytest.approx(expected)
    assert math.isnan(detectable_difference([0.1]))


def test_aloha_dap_vs_scratch_cannot_say_with_three_seeds():
    result = paired_comparison(DAP, SCRATCH, +1)
    assert result.n_units == 3 and result.difference == pytest.approx(0.10)
    assert result.differences == pytest.approx([0.04, 0.20, 0.06])
    assert result.p_value == pytest.approx(0.25)  # 2 of the 8 sign flips are as extreme
    assert result.low > 0  # the percentile interval alone would have said "agrees"
    assert result.verdict == CANNOT_SAY
    text = result.text()
    assert "n = 3 units" in text and "21.7 points" in text and "cannot go below 0.25" in text


def test_paired_small_cases_and_errors():
    one = paired_comparison([0.3], [0.1], +1)
    assert one.verdict == CANNOT_SAY and math.isnan(one.low) and "cannot be estimated" in one.text()
    same = paired_comparison([0.3] * 8, [0.1] * 8, +1)
    assert (same.low, same.high) == pytest.approx((0.2, 0.2)) and same.verdict == AGREES
    assert smallest_sign_flip_p(3) == 0.25 and smallest_sign_flip_p(6) < 0.05
    with pytest.raises(ValueError, match="expected_sign"):
        paired_comparison([0.1, 0.2], [0.1, 0.2], 0)
    with pytest.raises(ValueError, match="matched"):
        paired_comparison({0: 0.1, 1: 0.2}, {0: 0.1, 2: 0.2}, 1)
    with pytest.raises(ValueError, match="same number"):
        paired_comparison([0.1, 0.2], [0.1], 1)


def test_paired_mapping_matches_by_key():
    reordered = {2: SCRATCH[2], 0: SCRATCH[0], 1: SCRATCH[1]}
    assert paired_comparison(DAP, reordered, +1) == paired_comparison(DAP, SCRATCH, +1)


def test_rank_agreement_k3_cannot_reach_agrees():
    result = rank_agreement([0.50, 0.47, 0.40], [0.73, 0.72, 0.69])
    assert result.rho == pytest.approx(1.0)
    assert result.p_value == pytest.approx(1 / 6)
    assert result.verdict == CANNOT_SAY
    assert "k = 3" in result.text() and "1/3!" in result.text()


@pytest.mark.parametrize("k", [4, 5, 6])
def test_rank_p_is_direct_enumeration(k):
    rng = np.random.default_rng(k)
    ours, paper = rng.normal(size=k), rng.normal(size=k)
    rho = spearman(ours, paper)
    null = np.array([spearman(np.array(perm), paper) for perm in itertools.permutations(ours)])
    result = rank_agreement(ours, paper)
    assert result.p_value == pytest.approx(np.mean(null >= rho - 1e-12))
    assert result.p_against == pytest.approx(np.mean(null <= rho + 1e-12))


def test_rank_agreement_verdicts():
    paper = np.arange(7.0)
    assert rank_agreement(paper + 1, paper).verdict == AGREES  # p = 1/5040
    assert rank_agreement(-paper, paper).verdict == DISAGREES
    assert rank_agreement([1, 1, 1], [1, 2, 3]).verdict == CANNOT_SAY  # constant: rho is NaN


def test_effect_size_needed():
    z = stats.norm.ppf(0.975) + stats.norm.ppf(0.8)
    assert effect_size_needed(0.05, 0.10) == math.ceil((z * 0.10 / 0.05) ** 2)
    assert effect_size_needed(-0.05, 0.10) == effect_size_needed(0.05, 0.10)
    assert effect_size_needed(0.5, 0.01) == 6  # the sign-flip floor at alpha = 0.05
    assert effect_size_needed(0.01, 0.10) > effect_size_needed(0.05, 0.10)
    with pytest.raises(ValueError, match="non-zero"):
        effect_size_needed(0.0, 0.1)


def test_rank_agreement_monte_carlo_above_k8():
    paper = np.arange(10.0)
    result = rank_agreement(paper, paper, resamples=999, seed=2)
    assert result.p_value == pytest.approx(1 / 1000)  # scipy counts the observed ordering once
    assert result.verdict == AGREES and result == rank_agreement(paper, paper, resamples=999, seed=2)
