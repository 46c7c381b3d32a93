"""``DIR/report.md``, ``DIR/results.csv`` and ``DIR/figures/*.png``: the study's tables in the
paper's forms, each beside the paper's numbers, and its findings with a three-valued verdict.

The unit of replication is the training seed (with the task, and the LAM context where a finding
averages over several): episodes of one seed share its weights, so every pooled success is the
mean over seed x task units with a cluster-bootstrap interval (``statistics.pooled_success``);
Wilson intervals appear only for one seed's episodes. A finding is a paired comparison of matched
cells, in which only the axis under study differs (``statistics.paired_comparison``): the mean
paired difference, its 95% interval, the sign-flip p, the number of units and a verdict of
"agrees", "disagrees" or "cannot say", beside the paper's own difference and the units it would
take to see it. The report opens with a table of every finding.

Tables are like for like: an analysis that varies one axis (the paradigm, the strength, d_z, the
normalization, the strategy) averages only over the settings of the other axes that appear with
every value of it (its "matched contexts"), so a paradigm is never compared on other
regularizers than its rivals.
"""

from __future__ import annotations

import math
import os
import platform
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from latent_gym.atomic_files import write_text
from latent_gym.study import paper
from latent_gym.study.layout import read_plan, read_spec, spec_summary
from latent_gym.study.spec import STAGE_KINDS
from latent_gym.study.table import CONFIG_KEYS, LAM_KEYS, by_configuration, cell_rows, configuration, task_counts, write_csv

REPORT_FILE = "report.md"
CSV_FILE = "results.csv"
FIGURES_DIR = "figures"
PAPER_SHIFT = 0
"""The paper trains its policies without random-shift augmentation."""
PROXY_SIGNS = (
    ("-Linear probe", "linear_probe", -1.0),
    ("-MLP probe", "mlp_probe", -1.0),
    ("SSIM gain", "ssim_gain", 1.0),
    ("MSE gain", "mse_gain", 1.0),
    ("Composite", "composite", 1.0),
)
"""(title, column, sign): probes enter negated so that larger is better everywhere (as the paper does)."""
RECONSTRUCTION_PROXIES = ("SSIM gain", "MSE gain")
PROBE_PROXIES = ("-Linear probe", "-MLP probe")
POLICY_KEYS = ("normalize_latents", "strategy", "random_shift")
"""The configuration keys of the policy stages: settings of one LAM that share its training."""
UNITS = "a unit: LAM x seed x task, policy settings averaged"


# ----------------------------------------------------------------------------------- helpers
def _statistics():
    from latent_gym.evaluation import statistics  # lazily: it loads torch through latent_gym.evaluation

    return statistics


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _pct(value) -> str:
    return f"{100 * value:.1f}%" if _finite(value) else "n/a"


def _num(value, digits: int = 4) -> str:
    return f"{value:.{digits}f}" if _finite(value) else "n/a"


def _mean(values) -> float:
    values = [v for v in values if _finite(v)]
    return sum(values) / len(values) if values else float("nan")


def _registry():
    from latent_gym.policies.strategies import STRATEGIES  # lazily: importing latent_gym.study loads no torch

    return STRATEGIES


def _strategy(name: str):
    return _registry()[name]


def _ordered(names) -> list[str]:
    """``names`` in the strategy registry's order."""
    names = set(names)
    return [name for name in _registry().names() if name in names]


def _proxy_strategies() -> list[str]:
    """The strategies whose policies the proxy correlation and the normalization gap read (the paper: DAP, LAP)."""
    return [s.name for s in _registry() if s.proxy_study]


def _lam_rows(rows: list[dict]) -> list[dict]:
    return [row for row in rows if _strategy(row["strategy"]).uses_latents]


def _baseline_rows(rows: list[dict]) -> list[dict]:
    return [row for row in rows if not _strategy(row["strategy"]).uses_latents]


def matched(rows: list[dict], vary: Sequence[str]) -> tuple[list[dict], int, bool]:
    """The rows of contexts (every other configuration key) that hold every value of ``vary``;
    (rows, contexts kept, balanced). With no complete context every row is kept (unbalanced)."""
    others = _context(*vary)
    values = {tuple(row[key] for key in vary) for row in rows}
    contexts: dict[tuple, list[dict]] = {}
    for row in rows:
        contexts.setdefault(tuple(_hashable(row[key]) for key in others), []).append(row)
    kept = [group for group in contexts.values() if {tuple(row[key] for key in vary) for row in group} == values]
    if not kept:
        return rows, len(contexts), False
    return [row for group in kept for row in group], len(kept), True


def _context(*vary: str) -> list[str]:
    """The configuration keys that must be equal for two cells to be matched on ``vary`` (the
    paradigm's label follows its choice)."""
    return [key for key in CONFIG_KEYS if key not in vary and key != "paradigm"]


def _hashable(value):
    return None if isinstance(value, float) and math.isnan(value) else value


def _lam_mean(rows: list[dict], column: str) -> float:
    """The mean of a LAM-level column (a proxy) over the distinct LAMs of ``rows``, each counted once."""
    per_lam = {tuple(_hashable(row[key]) for key in LAM_KEYS): row[column] for row in rows}
    return _mean(per_lam.values())


def _stand_ins(rows: list[dict]) -> str:
    components = sorted({row["components"] for row in rows if row["components"] not in ("none", "n/a", "")})
    used = "; ".join(components) if components else "none (these LAMs run no frozen feature encoder or flow estimator)"
    return f"Frozen components: {used}."


def _stand_in_note(rows: list[dict]) -> str:
    """The stand-ins the LAMs of ``rows`` ran ("random-conv for DINOv2; DIS flow for RAFT"), "" for none."""
    notes = sorted({note for row in rows for note in (row.get("stand_ins") or "").split("; ") if note})
    return "; ".join(notes)


def _shift_text(shift) -> str:
    if shift == "":
        return "the policies' random shift is not recorded (a plan from before the axis)"
    paper_setting = "the paper's setting: no augmentation" if shift == PAPER_SHIFT else "NOT the paper's setting: it uses none"
    return f"random shift {shift} px ({paper_setting})"


def _paper_shift_rows(rows: list[dict]) -> tuple[list[dict], object]:
    """The rows of one random-shift setting, the paper's (0 px) where the study has it; and that setting."""
    shifts = sorted({row["random_shift"] for row in rows if row["random_shift"] != ""})
    if not shifts:
        return rows, ""
    shift = PAPER_SHIFT if PAPER_SHIFT in shifts else shifts[0]
    return [row for row in rows if row["random_shift"] == shift], shift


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


class _Figures:
    def __init__(self, folder: Path) -> None:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt

        self.plt, self.folder, self.written = plt, folder, []
        folder.mkdir(parents=True, exist_ok=True)

    def save(self, figure, name: str) -> str:
        path = self.folder / name
        figure.tight_layout()
        figure.savefig(path, dpi=110)
        self.plt.close(figure)
        self.written.append(path)
        return f"![{name}]({FIGURES_DIR}/{name})"


# ---------------------------------------------------------------------------------- sections
def _cells_table(pooled: list[dict]) -> list[str]:
    tasks = sorted({task for row in pooled for task in row["tasks"]})
    short = {
        task: task.split("|")[0].split("/")[-1] + ("" if task.endswith("|default") else f" ({task.split('|')[1]})")
        for task in tasks
    }
    lines = [
        "| configuration | strategy | shift | seeds | -Linear | -MLP | SSIM gain | MSE gain | composite | success [95% CI] | per seed | "
        + "".join(f"{short[t]} | " for t in tasks)
        + "FDM head | λ (eff.) | training s |",
        "|" + "---|" * (14 + len(tasks)),
    ]
    for row in sorted(
        pooled,
        key=lambda r: (
            not _strategy(r["strategy"]).uses_latents,
            r["paradigm"],
            r["regularizer"],
            str(r["reg_weight"]),
            r["latent_dim"],
            r["fdm_head"],
            str(r["normalize_latents"]),
            r["strategy"],
            str(r["random_shift"]),
        ),
    ):
        lam = _strategy(row["strategy"]).uses_latents
        name = _config_name(row) if lam else f"{row['strategy']} (no LAM)"
        per_task = "".join(f"{_pct(row['tasks'][t]['rate']) if t in row['tasks'] else 'n/a'} | " for t in tasks)
        strength = f"{row['reg_weight']:g} ({row['effective_reg_strength']:.3g})" if lam else ""
        one_seed = " (1 seed: Wilson)" if row["success_interval"] == "wilson" else ""
        per_seed = " / ".join(f"{100 * rate:.0f}%" for _, rate in sorted(row["seed_success"].items()))
        lines.append(
            f"| {name} | {row['strategy']} | {row['random_shift']} | {','.join(map(str, row['seeds']))} | {_num(-row['linear_probe'])} | "
            f"{_num(-row['mlp_probe'])} | {_num(row['ssim_gain'])} | {_num(row['mse_gain'])} | {_num(row['composite'])} | "
            f"{_pct(row['success'])} [{_pct(row['success_low'])}, {_pct(row['success_high'])}]{one_seed} | {per_seed} | {per_task}"
            f"{row['fdm_head'] or '-'} | {strength or '-'} | {row['training_s']:.0f} |"
        )
    return lines


def _config_name(row: dict) -> str:
    norm = ", normalized" if row["normalize_latents"] is True else ""
    reduction = f", {row['recon_reduction']}-reduced" if row["recon_reduction"] not in ("mean", "") else ""
    return f"{row['paradigm']} ({row['paradigm_choice']}), {row['regularizer']}({row['reg_weight']:g}), d_z={row['latent_dim']}{reduction}{norm}"


def _paradigms(rows: list[dict], figures: _Figures, findings: list[Finding]) -> list[str]:
    rows = _lam_rows(rows)
    choices = sorted({(row["paradigm"], row["paradigm_choice"]) for row in rows})
    lines = ["## Q1: paradigms x integration strategies", ""]
    if len(choices) < 2:
        return lines + ["Fewer than two paradigms in this study: no comparison.", ""]
    kept, contexts, balanced = matched(rows, ("paradigm_choice",))
    strategies = _ordered(r["strategy"] for r in kept)
    of_choice = {c: [r for r in kept if r["paradigm_choice"] == c[1]] for c in choices}
    table = {(c, s): _pooled_rate([r for r in of_choice[c] if r["strategy"] == s]) for c in choices for s in strategies}
    overall = {c: _pooled_rate(of_choice[c]) for c in choices}
    lines += [
        f"Success pooled over seed x task units of {contexts} matched context(s) (the same regularizer, d_z, head, normalization, "
        f"strategy and shift{'' if balanced else '; NOT balanced: no context holds every paradigm'}), {len(kept)} cells; "
        "the mean column has the 95% cluster-bootstrap interval.",
        "",
        "| paradigm | " + " | ".join(strategies) + " | mean [95% CI] | the paper's mean |",
        "|" + "---|" * (len(strategies) + 3),
    ]
    # A choice whose LAMs ran a stand-in (random-conv for DINOv2, OpenCV flow for RAFT) is not the
    # paper's method: it is named so in the table, and the paper's claims about it get "cannot say".
    stand_in = {c: _stand_in_note(of_choice[c]) for c in choices}
    for choice in sorted(choices, key=lambda c: -overall[c] if _finite(overall[c]) else 0):
        label = choice[0]
        theirs = paper.PARADIGM_RANKING.get(label)
        shown = "-" if theirs is None else f"{theirs} (not compared: stand-in)" if stand_in[choice] else f"{theirs}"
        named = f"{label} ({choice[1]})" + (f", stand-in: {stand_in[choice]}" if stand_in[choice] else "")
        lines.append(
            f"| {named} | "
            + " | ".join(_pct(table[choice, s]) for s in strategies)
            + f" | {_pooled_text(of_choice[choice])} | {shown} |"
        )
    paper_order = " > ".join(f"{name} {value:.4f}" for name, value in paper.PARADIGM_RANKING.items())
    lines += [
        "",
        f"The paper (d_z=64, λ=1e-6, mean over LIBERO, LIBERO-Plus, RoboTwin2.0 and five strategies): {paper_order}.",
        "",
    ]
    # Pairs: the paper's best among ours against each other paradigm it ranks.
    ranked = [c for c in choices if c[0] in paper.PARADIGM_RANKING]
    if ranked:
        top = max(ranked, key=lambda c: paper.PARADIGM_RANKING[c[0]])
        for other in (c for c in ranked if c != top):
            a, b = _matched_units(kept, "paradigm_choice", (top[1],), (other[1],))
            note = "; ".join(sorted({n for n in (stand_in[top], stand_in[other]) if n}))
            lines += _record(
                findings,
                _paired(
                    "Q1",
                    f"{top[0]} - {other[0]}",
                    f"the paper: {top[0]} > {other[0]}",
                    a,
                    b,
                    stand_in=note,
                    paper_effect=paper.PARADIGM_RANKING[top[0]] - paper.PARADIGM_RANKING[other[0]],
                    paper_source="Q1's ranking: the mean of Table main_results over 3 benchmarks and 5 strategies",
                ),
            )
    # The ranking: only paradigms whose LAMs ran the paper's components; several choices of one
    # label (two flow backends) count as their mean.
    left_out = {c[0]: stand_in[c] for c in ranked if stand_in[c]}
    common = [c for c in ranked if c[0] not in left_out and _finite(overall[c])]
    labels = sorted({c[0] for c in common})
    claim = (
        "the paper's order: " + " > ".join(sorted(labels, key=lambda label: -paper.PARADIGM_RANKING[label])) if labels else "-"
    )
    excluded = (
        " Left out, their cells ran a stand-in for the paper's component: "
        + "; ".join(f"{label} ({note})" for label, note in sorted(left_out.items()))
        + "."
        if left_out
        else ""
    )
    if len(labels) >= 3:
        ours = [_mean(overall[c] for c in common if c[0] == label) for label in labels]
        finding = _ranking(
            "Q1",
            "paradigm ranking",
            claim,
            ours,
            [paper.PARADIGM_RANKING[label] for label in labels],
            f"our pooled means of {', '.join(labels)} against the paper's; our best is "
            f"{labels[int(np.argmax(ours))]} (the paper's: LAPO).{excluded}",
        )
    else:
        detail = (
            f"only {len(labels)} of our paradigms that run the paper's components are in its ranking ({', '.join(labels) or 'none'}); "
            f"a rank correlation needs 3.{excluded}"
        )
        note = "; ".join(sorted(set(left_out.values())))
        verdict = f"cannot say (stand-in: {note})" if note else "cannot say"
        finding = Finding("Q1", "paradigm ranking", claim, verdict, "-", "-", "-", str(len(labels)), detail)
    lines += [*_record(findings, finding), "", _stand_ins(kept), ""]
    plt = figures.plt
    theirs_map = paper.paradigm_strategy_means()
    shown_theirs = [c for c in choices if c[0] in theirs_map]
    figure, axes = plt.subplots(
        1, 2 if shown_theirs else 1, figsize=(5 + 4 * bool(shown_theirs), 0.5 * len(choices) + 2), squeeze=False
    )
    grid = np.array([[table[c, s] for s in strategies] for c in choices], dtype=float)
    _heatmap(axes[0][0], grid, [f"{c[0]} ({c[1]})" for c in choices], strategies, "ours: pooled success")
    if shown_theirs:
        paper_grid = np.array([[theirs_map[c[0]].get(s, np.nan) for s in strategies] for c in shown_theirs], dtype=float)
        _heatmap(axes[0][1], paper_grid, [c[0] for c in shown_theirs], strategies, "the paper (mean of 3 benchmarks)")
    lines += [figures.save(figure, "paradigm_strategy.png"), ""]
    return lines


def _heatmap(axis, values, rows, columns, title) -> None:
    image = axis.imshow(values, cmap="viridis", aspect="auto")
    axis.set_xticks(range(len(columns)), columns, rotation=30)
    axis.set_yticks(range(len(rows)), rows, fontsize=8)
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if np.isfinite(values[i, j]):
                axis.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", color="white", fontsize=8)
    axis.set_title(title, fontsize=10)
    axis.figure.colorbar(image, ax=axis, fraction=0.046)


def _strengths(rows: list[dict], figures: _Figures, findings: list[Finding]) -> list[str]:
    rows = _lam_rows(rows)
    lines = ["## Q2: regularizer x strength", ""]
    kept, contexts, balanced = matched(rows, ("regularizer", "reg_weight"))
    regularizers = sorted({row["regularizer"] for row in kept})
    if len({(r["regularizer"], r["reg_weight"]) for r in kept}) < 2:
        return lines + ["Only one regularizer setting in this study: no sweep.", ""]
    lines += [
        f"Success pooled over seed x task units of {contexts} matched context(s){'' if balanced else ' (NOT balanced)'}, with its 95% "
        "cluster-bootstrap interval; the proxies are means over the LAMs. λ as set, and in brackets its effective strength against "
        "a summed reconstruction error (the paper's ‖·‖²; see docs/lam.md, `recon_reduction`).",
        "",
        "| regularizer | λ (effective) | success [95% CI] | composite | SSIM gain | MSE gain | -Linear | -MLP | cells |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    picks, paired = [], []
    figure, axes = figures.plt.subplots(1, 2, figsize=(10, 3.6))
    for name in regularizers:
        weights = sorted({r["reg_weight"] for r in kept if r["regularizer"] == name})
        points = []
        for weight in weights:
            group = [r for r in kept if r["regularizer"] == name and r["reg_weight"] == weight]
            success, composite = _pooled_rate(group), _lam_mean(group, "composite")
            points.append((weight, success, composite))
            lines.append(
                f"| {name} | {weight:g} ({_lam_mean(group, 'effective_reg_strength'):.3g}) | {_pooled_text(group)} | {_num(composite)} | "
                f"{_num(_lam_mean(group, 'ssim_gain'))} | {_num(_lam_mean(group, 'mse_gain'))} | "
                f"{_num(-_lam_mean(group, 'linear_probe'))} | {_num(-_lam_mean(group, 'mlp_probe'))} | {len(group)} |"
            )
        if name == "ae" or len(points) < 2:
            if name == "ae" and points:
                for axis, index in zip(axes, (1, 2)):
                    axis.axhline(points[0][index], color="grey", linestyle="--", label="ae")
            continue
        x = [p[0] if p[0] > 0 else 1e-12 for p in points]
        axes[0].plot(x, [p[1] for p in points], marker="o", label=name)
        axes[1].plot(x, [p[2] for p in points], marker="o", label=name)
        by_success = max(points, key=lambda p: p[1] if _finite(p[1]) else -1)[0]
        by_composite = max(points, key=lambda p: p[2] if _finite(p[2]) else -1e9)[0]
        recommended = paper.RECOMMENDED_STRENGTHS.get(name)
        if recommended is None:
            continue
        ours = next((w for w in weights if math.isclose(w, recommended)), None)
        if ours is None:
            picks.append(
                f"{name}: our composite picks λ={by_composite:g} and success peaks at λ={by_success:g}; the paper's {recommended:g} is "
                f"not in our sweep ({', '.join(f'{w:g}' for w in weights)})."
            )
            continue
        picks.append(
            f"{name}: our composite picks λ={by_composite:g} and our success peaks at λ={by_success:g}; the paper picks "
            f"{recommended:g} by its composite ({len(weights)} strengths; point estimates: the findings below test them)."
        )
        of_regularizer = [r for r in rows if r["regularizer"] == name]
        for weight in (w for w in weights if w != ours):
            a, b = _matched_units(of_regularizer, "reg_weight", (ours,), (weight,))
            paired += _record(
                findings,
                _paired(
                    "Q2", f"{name} λ={ours:g} - λ={weight:g}", f"the paper: its recommended λ={ours:g} is best for {name}", a, b
                ),
            )
    for axis, title in zip(axes, ("success", "composite (SSIM + MSE gain - MLP - Linear)")):
        axis.set_xscale("log")
        axis.set_xlabel("λ_reg")
        axis.set_title(title, fontsize=10)
        axis.legend(fontsize=8)
    if paired:
        paired.append(
            "  The paper's text quotes no success difference between strengths (Fig. lambda_selection plots the proxies), so no "
            "units-for-its-effect figure."
        )
    lines += [
        "",
        *(f"- {line}" for line in picks),
        *paired,
        "",
        _stand_ins(kept),
        "",
        figures.save(figure, "success_vs_lambda.png"),
        "",
    ]
    return lines


def _strategies(rows: list[dict], findings: list[Finding]) -> list[str]:
    lines = ["## Q3: integration strategies", ""]
    at_shift, shift = _paper_shift_rows(rows)
    lam_rows = _lam_rows(at_shift)
    strategies = _ordered(r["strategy"] for r in lam_rows)
    if len(strategies) < 2:
        return lines + ["Fewer than two integration strategies in this study: no ranking.", "", *_augmentation(rows, findings)]
    kept, contexts, balanced = matched(lam_rows, ("strategy",))
    baselines = _ordered(r["strategy"] for r in _baseline_rows(at_shift))
    baseline_rows = _baseline_rows(at_shift)
    of = {s: [r for r in kept if r["strategy"] == s] for s in strategies}
    ours = {s: _pooled_rate(of[s]) for s in strategies}
    theirs = paper.strategy_means()
    lines += [
        f"Cells: {_shift_text(shift)}. Success pooled over seed x task units of {contexts} matched LAM configuration(s)"
        f"{'' if balanced else ' (NOT balanced)'} with the 95% cluster-bootstrap interval, then each seed's own mean.",
        "",
        "| strategy | ours [95% CI] | per seed | the paper (mean of Design I-II rows, 3 benchmarks) |",
        "|---|---|---|---|",
        *(
            f"| {_strategy(s).label} | {_pooled_text(of[s], per_seed=True)} | {_num(theirs[s], 3) if s in theirs else '-'} |"
            for s in sorted(strategies, key=lambda s: -ours[s] if _finite(ours[s]) else 0)
        ),
        *(
            f"| {_strategy(s).label} (no latent actions) | {_pooled_text([r for r in baseline_rows if r['strategy'] == s], per_seed=True)} | - |"
            for s in baselines
        ),
        "",
    ]
    families = {family: [s for s in strategies if _strategy(s).family == family] for family in paper.FAMILY_RANKING}
    for higher, lower in zip(paper.FAMILY_RANKING, paper.FAMILY_RANKING[1:]):
        if not (families[higher] and families[lower]):
            continue
        a, b = _matched_units(kept, "strategy", families[higher], families[lower])
        name = " / ".join(_strategy(s).label for s in families[higher])
        lines += _record(
            findings,
            _paired(
                "Q3",
                f"{higher} family ({name}) - {lower}" if len(families[higher]) > 1 else f"{higher} - {lower}",
                f"the paper: {higher} > {lower}",
                a,
                b,
                paper_effect=paper.family_mean(families[higher]) - paper.family_mean(families[lower]),
                paper_source="Table main_results: the mean of the families' strategies over Design I-II rows and 3 benchmarks",
            ),
        )
    compared = [s for s in strategies if s in theirs and _finite(ours[s])]
    if len(compared) >= 3:
        order = " > ".join(_strategy(s).label for s in sorted(compared, key=lambda s: -theirs[s]))
        lines += _record(
            findings,
            _ranking(
                "Q3",
                "strategy ranking",
                f"the paper's order: {order}",
                [ours[s] for s in compared],
                [theirs[s] for s in compared],
                f"our pooled means of {len(compared)} strategies against the paper's means",
            ),
        )
    # Baselines run no LAM: a unit is seed x task, the strategy's side its mean over the matched LAMs.
    if "video-dap" in baselines and "dap" in strategies:
        a, b = _matched_units([*of["dap"], *baseline_rows], "strategy", ("dap",), ("video-dap",), **BASELINE_MATCH)
        lines += _record(
            findings,
            _paired(
                "Q3",
                "DAP - video-pretraining control",
                "control, not the paper's: latent actions help beyond pretraining on the same videos",
                a,
                b,
                units="a unit: seed x task; DAP averaged over the matched LAMs",
            ),
        )
    if "scratch" in baselines:
        for s in [*strategies, *(b for b in baselines if b != "scratch")]:
            source = of[s] if s in of else [r for r in baseline_rows if r["strategy"] == s]
            a, b = _matched_units([*source, *baseline_rows], "strategy", (s,), ("scratch",), **BASELINE_MATCH)
            latent = _strategy(s).uses_latents
            lines += _record(
                findings,
                _paired(
                    "Q3",
                    f"{_strategy(s).label} - scratch",
                    "the paper: pretraining with latent actions beats none"
                    if latent
                    else "control: video pretraining beats none",
                    a,
                    b,
                    units="a unit: seed x task" + ("; the strategy averaged over the matched LAMs" if latent else ""),
                    **(
                        {
                            "paper_effect": paper.real_world_gain(),
                            "paper_source": "Real-World Experiments: DAP on the latent-tuned VLM 317/400 vs the original 259/400; "
                            "its baseline is a pretrained VLM, ours a backbone from scratch",
                        }
                        if s == "dap"
                        else {}
                    ),
                ),
            )
    lines += ["", _stand_ins(kept), "", *_augmentation(rows, findings)]
    return lines


def _augmentation(rows: list[dict], findings: list[Finding]) -> list[str]:
    """A control beyond the paper: each strategy with a random shift against the same cells without it."""
    shifts = sorted({r["random_shift"] for r in rows if r["random_shift"] != ""})
    if len(shifts) < 2 or PAPER_SHIFT not in shifts:
        return []
    lines = [
        "### Control: random-shift augmentation",
        "",
        f"Not a question of the paper, which trains without augmentation ({PAPER_SHIFT} px): the same cells with and without the "
        "shift, per strategy, on the LAMs and settings run with both. Success pooled over seed x task units (95% cluster-bootstrap "
        "interval).",
        "",
        "| strategy | " + " | ".join(f"shift {v} px" for v in shifts) + " |",
        "|" + "---|" * (1 + len(shifts)),
    ]
    paired = []
    for s in _ordered(r["strategy"] for r in rows):
        of, _, balanced = matched([r for r in rows if r["strategy"] == s], ("random_shift",))
        if len({r["random_shift"] for r in of}) < 2 or not balanced:
            continue
        lines.append(
            f"| {_strategy(s).label} | "
            + " | ".join(_pooled_text([r for r in of if r["random_shift"] == v]) for v in shifts)
            + " |"
        )
        for shift in (v for v in shifts if v != PAPER_SHIFT):
            a, b = _matched_units(of, "random_shift", (shift,), (PAPER_SHIFT,))
            paired += _record(
                findings,
                _paired(
                    "Q3",
                    f"{_strategy(s).label}: shift {shift} - {PAPER_SHIFT} px",
                    f"control: the {shift} px shift helps",
                    a,
                    b,
                    units=UNITS if _strategy(s).uses_latents else "a unit: seed x task",
                ),
            )
    return [*lines, "", *paired, ""]


def _proxy_points(rows: list[dict], strategies: Sequence[str]) -> tuple[list[tuple], np.ndarray, np.ndarray]:
    """Configurations with a finite point for every strategy and proxy: (their LAM keys, proxies
    of shape (configurations, strategies, proxies) with the signs applied, success (configurations, strategies))."""
    by_lam: dict[tuple, dict[str, dict]] = {}
    for row in rows:
        by_lam.setdefault(tuple(_hashable(row[k]) for k in LAM_KEYS), {})[row["strategy"]] = row
    keys, proxies, success = [], [], []
    for key, of in by_lam.items():
        if not all(s in of for s in strategies):
            continue
        x = [[sign * of[s][column] for _, column, sign in PROXY_SIGNS] for s in strategies]
        y = [of[s]["success"] for s in strategies]
        if all(_finite(v) for v in (*y, *(v for point in x for v in point))):
            keys.append(key)
            proxies.append(x)
            success.append(y)
    shape = (len(keys), len(strategies))
    return keys, np.array(proxies, float).reshape(*shape, len(PROXY_SIGNS)), np.array(success, float).reshape(shape)


def _pearson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson's r over the last two axes flattened (configurations x strategies); NaN where either side is constant."""
    from scipy import stats

    x, y = x.reshape(*x.shape[:-2], -1), y.reshape(*y.shape[:-2], -1)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # a constant resample has no correlation: NaN, left out of the interval
        return stats.pearsonr(x, y, axis=-1).statistic


def _spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho (Pearson's r of average ranks, as ``scipy.stats.spearmanr``), batched like :func:`_pearson`."""
    from scipy import stats

    x, y = x.reshape(*x.shape[:-2], -1), y.reshape(*y.shape[:-2], -1)
    return _pearson(stats.rankdata(x, axis=-1)[..., None], stats.rankdata(y, axis=-1)[..., None])


def _over_configurations(x: np.ndarray, y: np.ndarray, statistic: Callable) -> tuple[float, float, float, float]:
    """``statistic(x, y)`` and its bootstrap over configurations (each resample draws whole configurations,
    all their points together): (value, low, high, two-sided bootstrap p of "value = 0").

    Resamples in which a side is constant have no correlation and are left out; with fewer than half
    of them finite the interval is NaN.
    """
    from scipy import stats

    statistics = _statistics()
    value = float(statistic(x, y))
    index = np.arange(len(x))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = stats.bootstrap(
            (index,),
            lambda picks, axis=-1: statistic(x[picks], y[picks]),
            vectorized=True,
            n_resamples=statistics.RESAMPLES,
            method="percentile",
            rng=0,
        )
    distribution = result.bootstrap_distribution[np.isfinite(result.bootstrap_distribution)]
    if distribution.size < statistics.RESAMPLES // 2:
        return value, float("nan"), float("nan"), float("nan")
    low, high = np.percentile(distribution, [2.5, 97.5])
    p = min(1.0, 2 * min(np.mean(distribution <= 0), np.mean(distribution >= 0)))
    return value, float(low), float(high), float(p)


def _bootstrap_finding(name: str, claim: str, x, y, statistic: Callable, configurations: int, group: str) -> Finding:
    """A Q4 finding: a difference of correlations, bootstrapped over configurations.

    The rule of ``paired_comparison``: "agrees" when the interval excludes 0 above and p <= 0.05,
    "disagrees" below, else "cannot say"; and, as a sign-flip test cannot reach 0.05 below 6 units,
    no verdict from fewer than 6 configurations (a bootstrap over 4 has 35 distinct resamples and
    an interval far too narrow).
    """
    statistics = _statistics()
    value, low, high, p = _over_configurations(x, y, statistic)
    enough = statistics.smallest_sign_flip_p(configurations) <= 0.05
    significant = enough and _finite(p) and p <= 0.05
    verdict = (
        statistics.AGREES
        if significant and low > 0
        else statistics.DISAGREES
        if significant and high < 0
        else statistics.CANNOT_SAY
    )
    interval = f"{low:+.2f} to {high:+.2f}" if _finite(low) else "n/a"
    p_text = f"< {1 / (statistics.RESAMPLES + 1):.2g}" if p == 0 else f"{p:.3g}"  # no resample on the other side of 0
    detail = (
        f"difference {value:+.2f} (95% CI {interval}), bootstrap p {p_text if p == 0 else '= ' + p_text}, n = {configurations} "
        f"configurations ({group}; resampling configurations)"
        + ("" if enough else "; fewer than 6 configurations give no verdict")
        + "."
    )
    return Finding("Q4", f"{name} ({group})", claim, verdict, f"{value:+.2f}", interval, p_text, str(configurations), detail)


def _reconstruction_over_probes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The mean Pearson r of the reconstruction metrics minus that of the probes; ``x``'s last axis is the proxy."""
    titles = [title for title, _, _ in PROXY_SIGNS]

    def mean_r(names):
        return np.mean([_pearson(x[..., titles.index(name)], y) for name in names], axis=0)

    return mean_r(RECONSTRUCTION_PROXIES) - mean_r(PROBE_PROXIES)


def _proxies(pooled: list[dict], figures: _Figures, findings: list[Finding]) -> list[str]:
    subsets = _proxy_strategies()
    labels = [_strategy(s).label for s in subsets]
    pooled_name = "+".join(subsets)
    rows, shift = _paper_shift_rows([r for r in _lam_rows(pooled) if r["strategy"] in subsets])
    lines = ["## Q4: proxy metrics vs closed-loop success", ""]
    flagged = [r for r in rows if r["correlation"]]
    chosen = flagged or rows
    unnormalized = [r for r in chosen if r["normalize_latents"] is False]
    chosen = unnormalized or chosen
    groups: dict[tuple, list[dict]] = {}
    for row in chosen:
        groups.setdefault((row["latent_dim"], row["fdm_head"]), []).append(row)
    sizes = {g: len({tuple(_hashable(r[k]) for k in LAM_KEYS) for r in members}) for g, members in groups.items()}
    lines += [
        f"Points: LAM configurations ({'the grids marked correlation = true' if flagged else 'every LAM configuration'}"
        f"{', unnormalized latents' if unnormalized else ''}; {_shift_text(shift)}) x their {' / '.join(labels)} policies, a "
        "point's success pooled over its seeds and tasks. As the paper recommends, correlations are computed within one d_z "
        "(and one FDM head: the gated head raises the reconstruction gains); this study has "
        + ", ".join(f"d_z={d}, {h or '-'} head: {sizes[d, h]} configuration(s)" for d, h in sorted(groups))
        + ". A table needs 3 configurations. The paper: 29 configurations (AE; λ ∈ {1e-2, 1e-4, 1e-6, 1e-8} x {VAE, Sparsity, "
        f"SIGReg, VQ}}; the 4 recommended strengths; d_z ∈ {{8, ..., 1024}}); {paper.PROXY_FINDING}, and "
        f"{paper.RECONSTRUCTION_FINDING}. Intervals: {_statistics().RESAMPLES} bootstrap resamples of the configurations (95%); "
        "leave-one-out: r without each configuration in turn.",
        "",
    ]
    tables = [g for g in sorted(groups) if sizes[g] >= 3]
    if not tables:
        return lines + ["No d_z and head with 3 or more configurations: no correlation.", "", _stand_ins(chosen), ""]
    figure, axes = figures.plt.subplots(
        len(tables), len(PROXY_SIGNS), figsize=(3.2 * len(PROXY_SIGNS), 3.2 * len(tables)), squeeze=False
    )
    titles = [title for title, _, _ in PROXY_SIGNS]
    for (dim, head), axis_row in zip(tables, axes):
        group = f"d_z={dim}, {head or '-'} head"
        lines += [
            f"### {group}: {sizes[dim, head]} configurations",
            "",
            "| proxy | policies | points | Pearson r [95% CI] | Spearman ρ [95% CI] | r leaving one configuration out |",
            "|---|---|---|---|---|---|",
        ]
        for subset in (*([s] for s in subsets), subsets):
            keys, x, y = _proxy_points(groups[dim, head], subset)
            name = "+".join(subset)
            for index, title in enumerate(titles):
                if len(keys) < 3:
                    lines.append(f"| {title} | {name} | {x.shape[0] * x.shape[1]} | n/a | n/a | n/a |")
                    continue
                xp = x[..., index]
                r, r_low, r_high, _ = _over_configurations(xp, y, _pearson)
                rho, rho_low, rho_high, _ = _over_configurations(xp, y, _spearman)
                # Leave-one-out needs 3 configurations left for r to mean anything.
                left_out = [float(_pearson(np.delete(xp, i, 0), np.delete(y, i, 0))) for i in range(len(keys))]
                finite = [v for v in left_out if _finite(v)] if len(keys) >= 4 else []
                worst = keys[int(np.nanargmin(left_out))] if finite else None
                loo = f"{min(finite):.2f} to {max(finite):.2f} (lowest without {_lam_name(worst)})" if finite else "n/a"
                lines.append(
                    f"| {title} | {name} | {xp.size} | {_num(r, 2)} [{_num(r_low, 2)}, {_num(r_high, 2)}] | "
                    f"{_num(rho, 2)} [{_num(rho_low, 2)}, {_num(rho_high, 2)}] | {loo} |"
                )
        keys, x, y = _proxy_points(groups[dim, head], subsets)
        if len(keys) < 3:
            lines += ["", f"Fewer than 3 configurations with every {pooled_name} point: no comparison.", ""]
            continue
        paired = []
        for index, title in enumerate(titles):
            paired += _record(
                findings,
                _bootstrap_finding(
                    f"{title}: Pearson r - Spearman ρ",
                    "the paper: Pearson above Spearman",
                    x[..., index],
                    y,
                    lambda xs, ys: _pearson(xs, ys) - _spearman(xs, ys),
                    len(keys),
                    f"{group}, {pooled_name}",
                ),
            )
        paired += _record(
            findings,
            _bootstrap_finding(
                "mean r of SSIM/MSE gain - mean r of the probes",
                "the paper: reconstruction metrics above probes",
                x,
                y,
                _reconstruction_over_probes,
                len(keys),
                f"{group}, {pooled_name}",
            ),
        )
        lines += ["", *paired, ""]
        for (title, _, _), index, axis in zip(PROXY_SIGNS, range(len(titles)), axis_row):
            for position, (strategy, marker) in enumerate(zip(subsets, "o^sDvP*")):
                axis.scatter(x[:, position, index], y[:, position], marker=marker, label=strategy, alpha=0.8)
            axis.set_title(f"{title} ({group})\nr={_num(float(_pearson(x[..., index], y)), 2)}", fontsize=8)
            axis.set_xlabel(title, fontsize=8)
            axis.set_ylabel("success", fontsize=8)
            axis.legend(fontsize=7)
    lines += [figures.save(figure, "proxy_vs_success.png"), "", _stand_ins(chosen), ""]
    return lines


def _lam_name(key: tuple | None) -> str:
    if key is None:
        return "-"
    values = dict(zip(LAM_KEYS, key))
    return f"{values['paradigm_choice']} {values['regularizer']}({values['reg_weight']:g})"


def _latent_dims(rows: list[dict], figures: _Figures, findings: list[Finding]) -> list[str]:
    rows = _lam_rows(rows)
    lines = ["## Q5: latent action dimensionality", ""]
    dims = sorted({r["latent_dim"] for r in rows})
    if len(dims) < 2:
        return lines + ["Only one d_z in this study: no sweep.", ""]
    kept, contexts, balanced = matched(rows, ("latent_dim",))
    strategies = _ordered(r["strategy"] for r in kept)
    of = {d: [r for r in kept if r["latent_dim"] == d] for d in dims}
    lines += [
        f"Success pooled over seed x task units of {contexts} matched context(s){'' if balanced else ' (NOT balanced)'}, with its "
        "95% cluster-bootstrap interval.",
        "",
        "| d_z | success [95% CI] | " + " | ".join(strategies) + " |",
        "|" + "---|" * (2 + len(strategies)),
    ]
    per_strategy = {(d, s): _pooled_rate([r for r in of[d] if r["strategy"] == s]) for d in dims for s in strategies}
    for d in dims:
        lines.append(f"| {d} | {_pooled_text(of[d])} | " + " | ".join(_pct(per_strategy[d, s]) for s in strategies) + " |")
    figure, axis = figures.plt.subplots(figsize=(5, 3.4))
    for s in strategies:
        axis.plot(dims, [per_strategy[d, s] for d in dims], marker="o", label=s)
    axis.plot(dims, [_pooled_rate(of[d]) for d in dims], marker="s", color="black", label="pooled")
    axis.axvline(paper.DZ_OPTIMUM, color="red", linestyle="--", label="paper's optimum")
    axis.set_xscale("log", base=2)
    axis.set_xlabel("d_z")
    axis.set_ylabel("success")
    axis.legend(fontsize=8)
    lines.append("")
    best = paper.DZ_OPTIMUM
    if best not in dims:
        lines.append(f"The paper's optimum d_z = {best} is not in our sweep ({dims}): no comparison.")
    for d in (d for d in dims if best in dims and d != best):
        a, b = _matched_units(rows, "latent_dim", (best,), (d,))
        effect = (
            {
                "paper_effect": paper.dz_32_vs_8(),
                "paper_source": "Q5's text, the mean of LIBERO-Plus "
                + f"{100 * paper.DZ_32_VS_8['LIBERO-Plus']:+.1f} and RoboTwin2.0 {100 * paper.DZ_32_VS_8['RoboTwin2.0']:+.1f} points",
            }
            if (best, d) == (32, 8)
            else {}
        )
        lines += _record(findings, _paired("Q5", f"d_z {best} - {d}", f"the paper: d_z = {best} is best", a, b, **effect))
    lines += ["", _stand_ins(kept), "", figures.save(figure, "success_vs_dz.png"), ""]
    return lines


def _normalization(rows: list[dict], figures: _Figures, findings: list[Finding]) -> list[str]:
    subsets = _proxy_strategies()
    rows = [r for r in _lam_rows(rows) if r["strategy"] in subsets]
    labels = " and ".join(_strategy(s).label for s in subsets)
    lines = [f"## Q5: latent normalization (unnormalized - normalized, {labels})", ""]
    others = [k for k in _context("normalize_latents") if k != "strategy"]
    methods: dict[tuple, list[dict]] = {}
    for row in rows:
        methods.setdefault(tuple(_hashable(row[k]) for k in others), []).append(row)
    gaps = []
    for members in methods.values():
        a, b = _matched_units(members, "normalize_latents", (False,), (True,))
        if a:
            gaps.append((_config_name({**members[0], "normalize_latents": False}), _mean(a[u] - b[u] for u in a)))
    if not gaps:
        return lines + ["No method was run both with and without latent normalization: no comparison.", ""]
    lines += [
        "Per method, the mean paired difference over its seed x task units (DAP and LAP averaged, as the paper does).",
        "",
        "| method | unnormalized - normalized |",
        "|---|---|",
        *(f"| {name} | {gap:+.3f} |" for name, gap in gaps),
        "",
    ]
    better = sum(gap > 0 for _, gap in gaps)
    lines.append(
        f"Unnormalized is better in {better} of {len(gaps)} methods (mean {_mean(g for _, g in gaps):+.4f}); the paper: "
        f"{paper.NORMALIZATION['better_unnormalized']} of {paper.NORMALIZATION['cases']} (mean {paper.NORMALIZATION['mean_gain']:+.4f})."
    )
    a, b = _matched_units(rows, "normalize_latents", (False,), (True,))
    lines += [""] + _record(
        findings,
        _paired(
            "Q5",
            "unnormalized - normalized",
            "the paper: unnormalized latents are better",
            a,
            b,
            units="a unit: LAM x seed x task, DAP and LAP averaged",
            paper_effect=paper.NORMALIZATION["mean_gain"],
            paper_source=f"Q5's text: the mean over {paper.NORMALIZATION['cases']} method x benchmark cases, DAP and LAP averaged",
        ),
    )
    figure, axis = figures.plt.subplots(figsize=(6, 0.35 * len(gaps) + 1.5))
    axis.barh([n for n, _ in gaps], [g for _, g in gaps], color=["#4c72b0" if g > 0 else "#dd8452" for _, g in gaps])
    axis.axvline(0, color="black", linewidth=0.8)
    axis.set_xlabel("success: unnormalized - normalized")
    axis.tick_params(axis="y", labelsize=7)
    lines += ["", _stand_ins(rows), "", figures.save(figure, "normalization.png"), ""]
    return lines


def _fdm_heads(rows: list[dict], findings: list[Finding]) -> list[str]:
    rows = _lam_rows(rows)
    heads = sorted({r["fdm_head"] for r in rows})
    lines = ["## FDM output head", ""]
    if heads:
        lines += [
            f"Every LAM records its head (`fdm_head` in results.csv and its checkpoint); this study ran: {', '.join(heads)}.",
            "",
        ]
    if len(heads) < 2:
        return lines + ['Only one head in this study: no comparison (run `fdm_head = ["gated", "plain"]` for one).', ""]
    others = [k for k in LAM_KEYS if k != "fdm_head"]
    designs: dict[tuple, dict] = {}
    for row in rows:
        designs.setdefault(tuple(row[k] for k in others), {}).setdefault(row["fdm_head"], []).append(row)
    lines += [
        "The gated head copies o_t where its gate is closed, which raises SSIM/MSE gain on mostly static frames; the plain head "
        "predicts the frame as the paper's decoder does, so only its gains compare with the paper's. Success pooled over seed x "
        "task units.",
        "",
        "| LAM | " + " | ".join(f"{h}: SSIM gain | {h}: MSE gain | {h}: success [95% CI]" for h in heads) + " |",
        "|" + "---|" * (1 + 3 * len(heads)),
    ]
    for key, groups in designs.items():
        if len(groups) < 2:
            continue
        cells = []
        for head in heads:
            group = groups.get(head, [])
            cells += [_num(_lam_mean(group, "ssim_gain")), _num(_lam_mean(group, "mse_gain")), _pooled_text(group)]
        lines.append(f"| {key[0]} {key[1]}({key[2]:g}) d_z={key[3]} | " + " | ".join(cells) + " |")
    if "gated" in heads and "plain" in heads:
        a, b = _matched_units(rows, "fdm_head", ("gated",), ("plain",))
        lines += ["", *_record(findings, _paired("FDM head", "gated - plain", "ours, not the paper's: gated > plain", a, b))]
    return lines + [""]


def _cost(plan: dict, root: Path) -> list[str]:
    from latent_gym.study.cache import read_record

    per_kind: dict[str, list[float]] = {}
    for stage in plan["stages"].values():
        record = read_record(root, stage) or {}
        if record.get("state") == "done":
            per_kind.setdefault(stage["kind"], []).append(float(record.get("seconds") or 0.0))
    total = sum(sum(v) for v in per_kind.values())
    lines = [
        "## Cost",
        "",
        f"Wall-clock seconds of the finished stages on {platform.machine()} with {os.cpu_count()} CPU cores (as recorded; shared "
        "stages once). A cell's training cost in the table above counts its LAM, annotation, pretraining and policy stages in full, "
        "shared or not.",
        "",
        "| stage | count | total s | mean s |",
        "|---|---|---|---|",
    ]
    for kind, seconds in sorted(per_kind.items(), key=lambda item: STAGE_KINDS.index(item[0])):
        lines.append(f"| {kind} | {len(seconds)} | {sum(seconds):.0f} | {sum(seconds) / len(seconds):.1f} |")
    lines += [f"| all | {sum(len(v) for v in per_kind.values())} | {total:.0f} | |", ""]
    return lines


def write_report(root: str | os.PathLike) -> Path:
    """Write ``report.md``, ``results.csv`` and ``figures/`` for the study folder ``root``; returns the report's path."""
    root = Path(root)
    plan = read_plan(root)
    summary = plan.get("summary") or spec_summary(read_spec(root))  # folders from before plan.json had it
    rows = cell_rows(root)
    write_csv(rows, root / CSV_FILE)
    pooled = by_configuration(rows)
    finished = [row for row in rows if _finite(row["success"])]
    figures = _Figures(root / FIGURES_DIR)
    findings: list[Finding] = []
    sections = [
        *_paradigms(finished, figures, findings),
        *_strengths(finished, figures, findings),
        *_strategies(finished, findings),
        *_proxies(pooled, figures, findings),
        *_latent_dims(finished, figures, findings),
        *_normalization(finished, figures, findings),
        *_fdm_heads(finished, findings),
    ]
    done = sum(row["done"] for row in rows)
    tasks = f"suite {summary['suite']}" if summary["suite"] else ", ".join(summary["tasks"])
    collect = summary["collect"]
    lines = [
        f"# Study {plan['name']!r}",
        "",
        summary["description"],
        "",
        f"{done} of {len(rows)} cells done ({len(pooled)} configurations with a closed-loop result). Tasks: {tasks}; "
        f"{collect['videos']} action-free videos, {collect['demos']} demos and {collect['probe']} probe episodes per task at "
        f"{collect['image_size']} px; evaluation: {summary['eval_episodes']} episodes per task. Spec: `{plan['source'] or 'inline'}` "
        f"(copied to `spec.toml`); every number below is in `{CSV_FILE}` (one row per cell).",
        "",
        "**Stand-ins.** The policy backbone is a small "
        f"{summary['policy_backbone']} (width {summary['policy_width']}) trained from scratch, standing in for the paper's "
        f"Qwen3-VL-4B; the LAMs are {summary['lam_backbone']} models, not the paper's 700M transformer. {_stand_ins(_lam_rows(rows))} "
        "A random-conv encoder stands in for DINOv2 wherever no DINOv2 weights were given, and OpenCV flow (DIS flow, Farneback "
        "flow) for RAFT wherever no RAFT weights were given: such rows are named after what they ran, and the paper's claims "
        'about the real methods get "cannot say (stand-in: ...)". SEA-RAFT runs only through `flow_backend = "sea_raft"` '
        "(ptlflow and a local checkpoint); a study without it has no SEA-RAFT row.",
        "",
        *_findings_table(findings),
        "## Cells",
        "",
        "Per configuration (a cell without its seed): success is the mean over its seed x task units with the 95% "
        "cluster-bootstrap interval (resampling seeds and tasks, then episodes within them); a configuration of one seed has "
        "the Wilson interval of its episodes instead. per seed: each seed's mean over the tasks; per task: the mean over seeds.",
        "",
        *_cells_table(pooled),
        "",
        "λ (eff.): the strength as set, then its effective strength against a summed reconstruction error.",
        "",
        *sections,
        *_cost(plan, root),
    ]
    path = root / REPORT_FILE
    write_text(path, "\n".join(lines) + "\n")
    return path
