"""Statistics for findings: seeds as the unit, paired comparisons, three-valued verdicts, rank agreement.

A *unit* is one training seed (or one seed x task pair): episodes within a unit share its weights,
so they are not independent draws of the method's success. Everything here resamples or permutes
units, and episodes only within them.

- :func:`pooled_success`: mean of per-unit success rates with a two-level cluster bootstrap
  interval (units, then episodes within each resampled unit).
- :func:`paired_comparison`: matched units of two cells (only the axis under study differs), the
  mean paired difference, its bootstrap interval, an exact sign-flip p-value and a verdict of
  ``"agrees"``, ``"disagrees"`` or ``"cannot say"``.
- :func:`rank_agreement`: Spearman's rho of our ordering against the paper's, with its exact
  permutation p-value.
- :func:`effect_size_needed`: how many units it would take to see the paper's own effect.

Rates are fractions in [0, 1]; texts print them as percent / percentage points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import stats

from latent_gym.evaluation.results import wilson_interval
from latent_gym.metrics.correlation import average_ranks, spearman

Outcomes = Sequence[bool] | tuple[int, int]
"""One unit's episodes: a list of per-episode successes, or ``(successes, episodes)``."""

Verdict = Literal["agrees", "disagrees", "cannot say"]

AGREES: Verdict = "agrees"
DISAGREES: Verdict = "disagrees"
CANNOT_SAY: Verdict = "cannot say"

RESAMPLES = 9999
"""Bootstrap resamples and Monte Carlo permutations (sign-flips are exact up to 2**13 units)."""


def _counts(outcomes: Outcomes) -> tuple[int, int]:
    """``(successes, episodes)`` of one unit's outcomes."""
    if isinstance(outcomes, tuple) and len(outcomes) == 2 and not isinstance(outcomes[0], (bool, np.bool_)):
        successes, episodes = int(outcomes[0]), int(outcomes[1])
    else:
        values = np.asarray(outcomes)
        if values.ndim != 1 or not np.isin(values, (0, 1)).all():
            raise ValueError(f"outcomes must be a list of bools or (successes, episodes), got {outcomes!r}")
        successes, episodes = int(values.sum()), int(values.size)
    if episodes <= 0 or not 0 <= successes <= episodes:
        raise ValueError(f"need 0 <= successes <= episodes and episodes > 0, got {(successes, episodes)!r}")
    return successes, episodes


def _labelled(units) -> tuple[list, list]:
    """Labels and values of a mapping (label -> value) or a sequence (labels 0..n-1)."""
    if isinstance(units, Mapping):
        return list(units.keys()), list(units.values())
    values = list(units)
    return list(range(len(values))), values


def cluster_bootstrap(
    successes, episodes, *, resamples: int = RESAMPLES, seed: int = 0, resample_episodes: bool = True
) -> np.ndarray:
    """Bootstrap distribution of the mean per-unit rate: resample units with replacement, then each drawn unit's episodes.

    Resampling a unit's episodes with replacement makes its success count Binomial(episodes, rate),
    which is how the second level is drawn. The units are drawn first, as
    ``Generator.integers(0, n, (resamples, n))``, the draw ``scipy.stats.bootstrap`` makes, so with
    ``resample_episodes=False`` this is scipy's one-level bootstrap of the unit rates.
    """
    s = np.asarray(successes, dtype=np.int64)
    n = np.asarray(episodes, dtype=np.int64)
    if s.shape != n.shape or s.ndim != 1 or s.size == 0:
        raise ValueError(f"successes and episodes must be equal-length 1-D, got {s.shape} and {n.shape}")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, s.size, (resamples, s.size))
    drawn_n = n[picks]
    if resample_episodes:
        drawn_s = rng.binomial(drawn_n, s[picks] / drawn_n)
    else:
        drawn_s = s[picks]
    return (drawn_s / drawn_n).mean(axis=1)


@dataclass(frozen=True)
class PooledSuccess:
    """Success pooled over units (training seeds, or seed x task pairs)."""

    rate: float
    """Mean of the per-unit rates: every unit weighs the same, whatever its episode count."""
    low: float
    """Lower end of the cluster-bootstrap interval (percentile)."""
    high: float
    """Upper end of the cluster-bootstrap interval."""
    labels: list
    """The units' labels (e.g. seeds, or (seed, task) pairs)."""
    unit_rates: list[float]
    """Per-unit success rates."""
    unit_counts: list[tuple[int, int]]
    """Per-unit ``(successes, episodes)``."""
    unit_wilson: list[tuple[float, float]] = field(repr=False)
    """Per-unit 95% Wilson intervals: the uncertainty of one unit's episodes only."""
    confidence: float = 0.95

    @property
    def n_units(self) -> int:
        return len(self.unit_rates)

    def text(self) -> str:
        per_unit = " / ".join(f"{100 * r:.0f}%" for r in self.unit_rates)
        episodes = sum(n for _, n in self.unit_counts)
        return (
            f"{100 * self.rate:.1f}% ({100 * self.confidence:.0f}% CI {100 * self.low:.1f}-{100 * self.high:.1f}%, "
            f"{self.n_units} units: {per_unit}; {episodes} episodes)"
        )


def pooled_success(
    units: Sequence[Outcomes] | Mapping[object, Outcomes],
    *,
    confidence: float = 0.95,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> PooledSuccess:
    """Pool success over units with a two-level cluster-bootstrap interval.

    :param units: one entry per training seed (or seed x task pair; each pair is one unit), as a
        sequence or a mapping from label to outcomes; outcomes are a list of per-episode bools or
        ``(successes, episodes)``.
    :param confidence: coverage of the interval.
    :param resamples: bootstrap resamples.
    :param seed: the bootstrap's seed (fixed, so a report is reproducible).

    The pooled rate is the mean of per-unit rates (equal to the episode-weighted rate when every
    unit ran the same episodes). The interval is the percentile interval of
    :func:`cluster_bootstrap`, so seed-to-seed spread widens it however many episodes each seed ran.
    """
    labels, values = _labelled(units)
    if not values:
        raise ValueError("pooled_success needs at least one unit")
    counts = [_counts(v) for v in values]
    s = np.array([c[0] for c in counts])
    n = np.array([c[1] for c in counts])
    rates = s / n
    distribution = cluster_bootstrap(s, n, resamples=resamples, seed=seed)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(distribution, [tail, 100 - tail])
    return PooledSuccess(
        rate=float(rates.mean()),
        low=float(low),
        high=float(high),
        labels=labels,
        unit_rates=[float(r) for r in rates],
        unit_counts=[(int(a), int(b)) for a, b in counts],
        unit_wilson=[wilson_interval(int(a), int(b)) for a, b in counts],
        confidence=confidence,
    )


def smallest_sign_flip_p(n: int) -> float:
    """Smallest two-sided p-value a sign-flip test over ``n`` units can give: 2 / 2**n (1 for n = 0)."""
    return min(1.0, 2.0 / 2.0**n)


def detectable_difference(differences, confidence: float = 0.95) -> float:
    """Smallest mean difference this design could tell from 0: t_{(1+c)/2, n-1} * sd / sqrt(n); NaN for n < 2."""
    d = np.asarray(differences, dtype=np.float64)
    if d.size < 2:
        return float("nan")
    return float(stats.t.ppf((1 + confidence) / 2, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size))


@dataclass(frozen=True)
class PairedComparison:
    """A finding: cell ``a`` minus cell ``b`` over matched units, beside the paper's expected sign."""

    difference: float
    """Mean over units of rate(a) - rate(b)."""
    low: float
    """Lower end of the bootstrap interval of the mean difference (NaN for one unit)."""
    high: float
    """Upper end of that interval."""
    p_value: float
    """Two-sided paired permutation (sign-flip over units) p-value."""
    n_units: int
    """Matched units."""
    detectable: float
    """Smallest difference this design could detect (see :func:`detectable_difference`); NaN for one unit."""
    unit_sd: float
    """Standard deviation of the per-unit differences (NaN for one unit): the input of :func:`effect_size_needed`."""
    expected_sign: int
    """+1: the paper finds a > b; -1: a < b."""
    verdict: Verdict
    """``"agrees"``, ``"disagrees"`` or ``"cannot say"`` (see :func:`paired_comparison`)."""
    differences: list[float] = field(repr=False)
    """Per-unit differences."""
    alpha: float = 0.05

    def text(self) -> str:
        if self.n_units < 2:
            return f"{self.verdict}: n = {self.n_units} unit, difference {100 * self.difference:+.1f} points; the detectable difference cannot be estimated from one unit"
        found = (
            f"difference {100 * self.difference:+.1f} points "
            f"({100 * (1 - self.alpha):.0f}% CI {100 * self.low:+.1f} to {100 * self.high:+.1f}), "
            f"sign-flip p = {self.p_value:.3g}, n = {self.n_units} units"
        )
        if self.verdict != CANNOT_SAY:
            return f"{self.verdict}: {found}"
        floor = smallest_sign_flip_p(self.n_units)
        limit = f"; with {self.n_units} units p cannot go below {floor:.3g}" if floor > self.alpha else ""
        return f"cannot say: {found}; smallest detectable difference {100 * self.detectable:.1f} points{limit}"


def _unit_rates(cell) -> tuple[list, np.ndarray]:
    labels, values = _labelled(cell)
    rates = []
    for v in values:
        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)):
            rates.append(float(v))
        else:
            s, n = _counts(v)
            rates.append(s / n)
    rates = np.asarray(rates, dtype=np.float64)
    if not np.isfinite(rates).all():
        raise ValueError(f"unit rates must be finite, got {rates.tolist()!r}")
    return labels, rates


def _mean_difference(x, y, axis=-1):
    return np.mean(x - y, axis=axis)


def paired_comparison(
    a: Sequence | Mapping,
    b: Sequence | Mapping,
    expected_sign: int,
    *,
    alpha: float = 0.05,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> PairedComparison:
    """Compare two cells over matched units and give a three-valued verdict.

    :param a: per-unit values of the first cell: rates in [0, 1], or outcomes (bools or
        ``(successes, episodes)``); a mapping is matched to ``b`` by its keys (e.g. ``(seed, task)``).
    :param b: the second cell, the same units in the same order (or the same keys).
    :param expected_sign: the paper's direction, +1 when it finds ``a`` better, -1 when worse.
    :param alpha: 1 - the interval's coverage, and the level of the permutation test.
    :param resamples: bootstrap resamples, and permutations when 2**n is larger.
    :param seed: the seed of both.

    The interval is the percentile bootstrap of the mean difference over units
    (``scipy.stats.bootstrap(..., paired=True)``); the p-value is the paired permutation test
    (``scipy.stats.permutation_test(..., permutation_type="samples")``, a sign flip per unit, exact
    when 2**n <= ``resamples``). With few units the percentile interval is too narrow (with 3 units it
    is about [min, max] of the differences), so the verdict needs both: ``"agrees"`` when the
    interval excludes 0 on the paper's side and p <= ``alpha``; ``"disagrees"`` when it excludes 0 on
    the other side and p <= ``alpha``; otherwise ``"cannot say"``. Sign flips cannot reach p <= 0.05
    below 6 units.
    """
    if expected_sign not in (1, -1):
        raise ValueError(f"expected_sign must be +1 or -1, got {expected_sign!r}")
    if isinstance(a, Mapping) != isinstance(b, Mapping) or (isinstance(a, Mapping) and set(a) != set(b)):
        raise ValueError("a and b must be matched: two sequences, or two mappings with the same keys")
    if isinstance(a, Mapping):
        b = {key: b[key] for key in a}
    _, x = _unit_rates(a)
    _, y = _unit_rates(b)
    if x.size != y.size or x.size == 0:
        raise ValueError(f"a and b need the same number of units (at least 1), got {x.size} and {y.size}")
    d = x - y
    n = int(d.size)
    if n < 2:
        nan = float("nan")
        return PairedComparison(float(d.mean()), nan, nan, 1.0, n, nan, nan, expected_sign, CANNOT_SAY, d.tolist(), alpha)
    if np.all(d == d[0]):
        low = high = float(d[0])  # every resample has the same mean
    else:
        ci = stats.bootstrap(
            (x, y),
            _mean_difference,
            paired=True,
            vectorized=True,
            n_resamples=resamples,
            confidence_level=1 - alpha,
            method="percentile",
            rng=seed,
        ).confidence_interval
        low, high = float(ci.low), float(ci.high)
    p = float(
        stats.permutation_test(
            (x, y),
            _mean_difference,
            permutation_type="samples",
            vectorized=True,
            n_resamples=resamples,
            alternative="two-sided",
            rng=seed,
        ).pvalue
    )
    significant = p <= alpha
    if significant and (low > 0 if expected_sign > 0 else high < 0):
        verdict = AGREES
    elif significant and (high < 0 if expected_sign > 0 else low > 0):
        verdict = DISAGREES
    else:
        verdict = CANNOT_SAY
    return PairedComparison(
        difference=float(d.mean()),
        low=low,
        high=high,
        p_value=p,
        n_units=n,
        detectable=detectable_difference(d, 1 - alpha),
        unit_sd=float(d.std(ddof=1)),
        expected_sign=expected_sign,
        verdict=verdict,
        differences=d.tolist(),
        alpha=alpha,
    )


@dataclass(frozen=True)
class RankAgreement:
    """Spearman's rho of our values against the paper's over the same k items."""

    rho: float
    """Spearman's rho (average ranks for ties); NaN when either side is constant."""
    p_value: float
    """One-sided permutation p-value toward agreement: the share of the k! orderings with rho >= ours."""
    p_against: float
    """One-sided toward disagreement: the share with rho <= ours."""
    k: int
    """Items ranked."""
    verdict: Verdict
    """``"agrees"`` when ``p_value <= alpha / 2``, ``"disagrees"`` when ``p_against <= alpha / 2``, else ``"cannot say"``."""
    alpha: float = 0.05

    def text(self) -> str:
        found = f"Spearman rho = {self.rho:+.2f} over k = {self.k} items, permutation p = {self.p_value:.3g}"
        floor = 1 / math.factorial(self.k)
        if self.verdict == CANNOT_SAY and floor > self.alpha / 2:
            found += f"; {self.k} items alone cannot reach a verdict (p >= 1/{self.k}! = {floor:.3g})"
        return f"{self.verdict}: {found}"


def rank_agreement(ours, paper, *, alpha: float = 0.05, resamples: int = RESAMPLES, seed: int = 0) -> RankAgreement:
    """Spearman's rho of ``ours`` against ``paper`` (same items, same order) with its permutation p-values.

    The null distribution pairs the paper's values with every ordering of ours
    (``scipy.stats.permutation_test(..., permutation_type="pairings")``): all k! orderings for
    k <= 8, ``resamples`` random ones (seeded) above. The verdict compares each one-sided p with
    alpha / 2, the two-sided level of :func:`paired_comparison`. With k = 3, rho = 1 has p = 1/6.
    """
    x = np.asarray(ours, dtype=np.float64).ravel()
    y = np.asarray(paper, dtype=np.float64).ravel()
    rho = spearman(x, y)
    k = int(x.size)
    if math.isnan(rho):
        return RankAgreement(rho, 1.0, 1.0, k, CANNOT_SAY, alpha)
    n_resamples = math.inf if k <= 8 else resamples
    # Permuting ours then ranking = permuting our ranks, so the statistic is Pearson's r of ranks, vectorized.
    rx, ry = average_ranks(x), average_ranks(y)
    ry = (ry - ry.mean()) / np.linalg.norm(ry - ry.mean())

    def statistic(ranks, axis=-1):
        centred = ranks - ranks.mean(axis=axis, keepdims=True)
        return (centred * ry).sum(axis=axis) / np.linalg.norm(centred, axis=axis)

    def p(alternative: str) -> float:
        # One sample with "pairings": its order is permuted against the paper's fixed one (k! orderings).
        test = stats.permutation_test(
            (rx,),
            statistic,
            permutation_type="pairings",
            vectorized=True,
            n_resamples=n_resamples,
            alternative=alternative,
            rng=seed,
        )
        return float(test.pvalue)

    p_for, p_against = p("greater"), p("less")
    verdict = AGREES if p_for <= alpha / 2 else DISAGREES if p_against <= alpha / 2 else CANNOT_SAY
    return RankAgreement(rho, p_for, p_against, k, verdict, alpha)


def effect_size_needed(paper_difference: float, unit_sd: float, alpha: float = 0.05, power: float = 0.8) -> int:
    """Units it would take to detect the paper's own difference, by the normal approximation.

    n = ((z_{1-alpha/2} + z_{power}) * unit_sd / |paper_difference|)**2, rounded up, where
    ``unit_sd`` is the standard deviation of the per-unit paired differences (e.g.
    :attr:`PairedComparison.unit_sd`). The t distribution would add a unit or two when n is small.
    The result is at least the units a sign-flip test needs to reach ``alpha`` at all (6 at 0.05).
    """
    if paper_difference == 0 or not math.isfinite(paper_difference):
        raise ValueError(f"paper_difference must be finite and non-zero, got {paper_difference!r}")
    if not unit_sd >= 0 or not math.isfinite(unit_sd):
        raise ValueError(f"unit_sd must be finite and >= 0, got {unit_sd!r}")
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"alpha and power must lie in (0, 1), got alpha={alpha!r}, power={power!r}")
    z = stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)
    normal = math.ceil((z * unit_sd / abs(paper_difference)) ** 2 - 1e-9)
    floor = next(n for n in range(1, 64) if smallest_sign_flip_p(n) <= alpha)
    return max(normal, floor)
