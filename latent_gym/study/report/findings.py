"""Pooled success over seed x task units, and the findings: ``Finding``, the matched units of a
comparison, paired comparisons and rankings with their verdicts, and the findings table."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from latent_gym.study.report.common import _finite, _hashable, _mean, _pct, _statistics
from latent_gym.study.table import LAM_KEYS, configuration, task_counts

POLICY_KEYS = ("normalize_latents", "strategy", "random_shift")
"""The configuration keys of the policy stages: settings of one LAM that share its training."""
UNITS = "a unit: LAM x seed x task, policy settings averaged"


# ------------------------------------------------------------------------- pooled success
def _units(rows: list[dict]) -> dict[tuple, tuple[int, int]]:
    """(configuration, seed, task) -> (successes, episodes) of the finished cells in ``rows``."""
    return {
        (configuration(row), row["seed"], task): counts
        for row in rows
        if _finite(row["success"])
        for task, counts in task_counts(row).items()
    }


def _pool(rows: list[dict]):
    """Success of ``rows`` pooled over their seed x task (x configuration) units, or None without a result."""
    units = _units(rows)
    return _statistics().pooled_success(units) if units else None


def _pooled_text(rows: list[dict], per_seed: bool = False) -> str:
    """``31.7% [22.0%, 41.3%]`` (the cluster-bootstrap interval over units); with ``per_seed`` a
    second table cell of each seed's own mean (``31.7% [...] | 30% / 25% / 40%``)."""
    pooled = _pool(rows)
    if pooled is None:
        return "n/a"
    text = f"{_pct(pooled.rate)} [{_pct(pooled.low)}, {_pct(pooled.high)}]"
    if per_seed:
        seeds: dict[int, list[float]] = {}
        for (_, seed, _), rate in zip(pooled.labels, pooled.unit_rates):
            seeds.setdefault(seed, []).append(rate)
        text += " | " + " / ".join(f"{100 * _mean(seeds[s]):.0f}%" for s in sorted(seeds))
    return text


def _pooled_rate(rows: list[dict]) -> float:
    pooled = _pool(rows)
    return float("nan") if pooled is None else pooled.rate


# -------------------------------------------------------------------------------- findings
@dataclass(frozen=True)
class Finding:
    """One row of the findings table: a comparison, the direction its verdict is about, and the verdict."""

    section: str
    name: str
    """What is compared (``LAP - DAP``)."""
    claim: str
    """The direction the verdict refers to, and whose claim it is (``the paper: LAP > DAP``, ``control: ...``)."""
    verdict: str
    difference: str
    interval: str
    p_value: str
    n: str
    detail: str
    """The whole sentence: numbers, units, the paper's own difference."""
    paper_effect: str = "-"
    units_needed: str = "-"

    def line(self) -> str:
        return f"- **{self.name}** ({self.claim}): **{self.verdict}**: {self.detail}"

    def row(self) -> str:
        return (
            f"| {self.section} | {self.name} | {self.claim} | {self.difference} | {self.interval} | {self.p_value} | {self.n} | "
            f"**{self.verdict}** | {self.paper_effect} | {self.units_needed} |"
        )


def _matched_units(
    rows: list[dict],
    axis: str,
    side_a: Sequence,
    side_b: Sequence,
    lam_keys: Sequence[str] = LAM_KEYS,
    policy_keys: Sequence[str] = POLICY_KEYS,
) -> tuple[dict, dict]:
    """Per unit the success of side a and of side b; a unit is a LAM (its ``lam_keys`` but ``axis``),
    a training seed and a task.

    A side is one or more values of ``axis`` (a family of strategies: their mean). Within a unit
    the two sides are paired per policy setting (strategy, normalization, shift, but ``axis``),
    and only settings that hold every value of both sides count; the unit's rate is the mean over
    them. Policy settings of one LAM share its training, so they are averaged, not counted as
    units of their own. Against a baseline without a LAM (:data:`BASELINE_MATCH`) the unit is seed
    x task, only the shift is paired, and a side's rate is its mean over the LAMs (and
    normalizations) it ran with.
    """
    unit_keys = [k for k in lam_keys if k != axis]
    policy_keys = [k for k in policy_keys if k != axis]
    wanted = (*side_a, *side_b)
    cells: dict[tuple, dict[tuple, dict[object, list[float]]]] = {}
    for row in rows:
        value = next((v for v in wanted if _same(row[axis], v)), _MISSING)
        if value is _MISSING or not _finite(row["success"]):
            continue
        lam = tuple(_hashable(row[k]) for k in unit_keys)
        setting = tuple(_hashable(row[k]) for k in policy_keys)
        for task, (successes, episodes) in task_counts(row).items():
            by_setting = cells.setdefault((lam, row["seed"], task), {})
            by_setting.setdefault(setting, {}).setdefault(value, []).append(successes / episodes)
    a, b = {}, {}
    for unit, by_setting in cells.items():
        complete = [by_value for by_value in by_setting.values() if all(v in by_value for v in wanted)]
        if complete:
            a[unit] = _mean(_mean(_mean(by_value[v]) for v in side_a) for by_value in complete)
            b[unit] = _mean(_mean(_mean(by_value[v]) for v in side_b) for by_value in complete)
    return a, b


_MISSING = object()
BASELINE_MATCH = {"lam_keys": (), "policy_keys": ("random_shift",)}
"""How a strategy is matched with a baseline that runs no LAM (scratch, the video-pretraining control)."""


def _same(value, wanted) -> bool:
    """Equal values of one axis: strengths within rounding, and a bool never equal to a number (``False == 0``)."""
    if isinstance(value, bool) or isinstance(wanted, bool):
        return value is wanted
    if isinstance(value, (int, float)) and isinstance(wanted, (int, float)):
        return math.isclose(value, wanted, rel_tol=1e-9)
    return value == wanted


def _paired(
    section: str,
    name: str,
    claim: str,
    a: dict,
    b: dict,
    *,
    units: str = UNITS,
    stand_in: str = "",
    paper_effect: float | None = None,
    paper_source: str = "",
) -> Finding | None:
    """The finding a - b over matched units (None when no unit holds both), tested in the direction
    a > b (``claim`` says whose); with ``stand_in`` its verdict is "cannot say (stand-in: ...)": our
    cells did not run the paper's method."""
    if not a:
        return None
    statistics = _statistics()
    comparison = statistics.paired_comparison(a, b, expected_sign=1)
    verdict = f"{statistics.CANNOT_SAY} (stand-in: {stand_in})" if stand_in else comparison.verdict
    detail = comparison.text().removeprefix(f"{comparison.verdict}: ") + f" ({units})"
    effect = needed = "-"
    if paper_effect is not None:
        effect = f"{100 * paper_effect:+.1f} pts"
        detail += f". The paper's difference: {effect} ({paper_source})"
        if _finite(comparison.unit_sd):
            needed = str(statistics.effect_size_needed(paper_effect, comparison.unit_sd))
            detail += (
                f"; seeing it at 80% power would take about {needed} units at our spread of unit differences"
                if comparison.unit_sd > 0
                else f"; our unit differences do not vary, so it would take the {needed} units a sign-flip test needs"
            )
    interval = "n/a" if not _finite(comparison.low) else f"{100 * comparison.low:+.1f} to {100 * comparison.high:+.1f}"
    return Finding(
        section,
        name,
        claim,
        verdict,
        f"{100 * comparison.difference:+.1f} pts",
        interval,
        f"{comparison.p_value:.3g}",
        str(comparison.n_units),
        detail + ".",
        effect,
        needed,
    )


def _ranking(section: str, name: str, claim: str, ours: Sequence[float], theirs: Sequence[float], items: str) -> Finding:
    """Our order against the paper's over k items, with the exact permutation p (k = 3 cannot agree alone)."""
    agreement = _statistics().rank_agreement(ours, theirs)
    detail = agreement.text().removeprefix(f"{agreement.verdict}: ") + f" ({items}; one-sided p toward the paper's order)."
    return Finding(
        section,
        name,
        claim,
        agreement.verdict,
        f"ρ = {agreement.rho:+.2f}",
        "-",
        f"{agreement.p_value:.3g}",
        str(agreement.k),
        detail,
    )


def _record(findings: list[Finding], finding: Finding | None) -> list[str]:
    """Add ``finding`` to the report's list; its line for the section (none for None)."""
    if finding is None:
        return []
    findings.append(finding)
    return [finding.line()]


def _findings_table(findings: list[Finding]) -> list[str]:
    lines = [
        "## Findings",
        "",
        "Every finding compares matched cells: only the axis under study differs (same LAM context, training seed and task). "
        "difference: the mean paired difference in success (percentage points; for Q4, in correlation), with its 95% bootstrap "
        "interval; p: the exact sign-flip p over the units (Q1 and Q3 rankings: the one-sided permutation p of Spearman's ρ; "
        "Q4: the bootstrap p over configurations); n: the units (rankings: the items). **agrees** / **disagrees**: the interval "
        'excludes 0 on the tested side / the other side and p <= 0.05; otherwise **cannot say**. The verdict refers to "tested"; '
        "rows marked control or ours are not claims of the paper. paper's difference: the paper's own effect where its text gives "
        "one; units for it: how many units it would take to see that effect at 80% power, at our spread of unit differences. "
        "A LAM is trained once and shared by the seeds, so for the LAM axes (paradigm, strength, d_z, head) the seeds "
        "replicate the policy stages of one LAM training each.",
        "",
    ]
    if not findings:
        return lines + ["No finding: the study has no two cells that differ in one axis only.", ""]
    return lines + [
        "| section | finding | tested | difference | 95% CI | p | n | verdict | paper's difference | units for it |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *(finding.row() for finding in findings),
        "",
    ]
