"""``DIR/report.md``, ``DIR/results.csv`` and ``DIR/figures/*.png``: the study's tables in the
paper's forms, each beside the paper's numbers with a line saying whether ours agree.

Comparisons are like for like: an analysis that varies one axis (the paradigm, the strength,
d_z, the normalization, the strategy) averages only over the settings of the other axes that
appear with every value of it (its "matched contexts"), so a paradigm is never compared on
other regularizers than its rivals. Success is the fraction of evaluation episodes with
``info["is_success"]``, pooled over the tasks, averaged over the training seeds.
"""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from latent_gym.atomic_files import write_text
from latent_gym.study import paper
from latent_gym.study.layout import read_plan, read_spec, spec_summary
from latent_gym.study.spec import STAGE_KINDS
from latent_gym.study.table import CONFIG_KEYS, LAM_KEYS, by_configuration, cell_rows, write_csv

REPORT_FILE = "report.md"
CSV_FILE = "results.csv"
FIGURES_DIR = "figures"
BOOTSTRAP_SAMPLES = 1000
PROXY_SIGNS = (
    ("-Linear probe", "linear_probe", -1.0),
    ("-MLP probe", "mlp_probe", -1.0),
    ("SSIM gain", "ssim_gain", 1.0),
    ("MSE gain", "mse_gain", 1.0),
    ("Composite", "composite", 1.0),
)
"""(title, column, sign): probes enter negated so that larger is better everywhere (as the paper does)."""


# ----------------------------------------------------------------------------------- helpers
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


def matched(rows: list[dict], vary: Sequence[str]) -> tuple[list[dict], int, bool]:
    """The rows of contexts (every other configuration key) that hold every value of ``vary``;
    (rows, contexts kept, balanced). With no complete context every row is kept (unbalanced)."""
    others = [key for key in CONFIG_KEYS if key not in vary and key not in ("paradigm",)]
    values = {tuple(row[key] for key in vary) for row in rows}
    contexts: dict[tuple, list[dict]] = {}
    for row in rows:
        contexts.setdefault(tuple(_hashable(row[key]) for key in others), []).append(row)
    kept = [group for group in contexts.values() if {tuple(row[key] for key in vary) for row in group} == values]
    if not kept:
        return rows, len(contexts), False
    return [row for group in kept for row in group], len(kept), True


def _hashable(value):
    return None if isinstance(value, float) and math.isnan(value) else value


def _spearman(x, y) -> float:
    from latent_gym.metrics import spearman

    return spearman(x, y) if len(x) >= 2 else float("nan")


def bootstrap_interval(x, y, statistic: Callable, samples: int = BOOTSTRAP_SAMPLES, seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of ``statistic(x, y)`` over resamples of the points (constant resamples skipped)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(samples):
        pick = rng.integers(0, len(x), len(x))
        value = statistic(x[pick], y[pick])
        if math.isfinite(value):
            values.append(value)
    if len(values) < samples // 10:
        return float("nan"), float("nan")
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def _stand_ins(rows: list[dict]) -> str:
    components = sorted({row["components"] for row in rows if row["components"] not in ("none", "n/a", "")})
    used = "; ".join(components) if components else "none (these LAMs run no frozen feature encoder or flow estimator)"
    return f"Frozen components: {used}."


def _agreement(agrees: bool | None, text: str, stand_in: str = "") -> str:
    """The verdict line; with ``stand_in`` ("random-conv for DINOv2") it is "cannot say
    (stand-in: ...)" whatever ``agrees`` is: our cells did not run the paper's method."""
    if stand_in:
        return f"Ours vs the paper: **cannot say (stand-in: {stand_in})**: {text}"
    verdict = {True: "**agrees**", False: "**does not agree**", None: "**cannot say**"}[agrees]
    return f"Ours vs the paper: {verdict}: {text}"


def _stand_in_note(rows: list[dict]) -> str:
    """The stand-ins the LAMs of ``rows`` ran ("random-conv for DINOv2; DIS flow for RAFT"), "" for none."""
    notes = sorted({note for row in rows for note in (row.get("stand_ins") or "").split("; ") if note})
    return "; ".join(notes)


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
        "| configuration | strategy | seeds | -Linear | -MLP | SSIM gain | MSE gain | composite | success [95% CI] | "
        + "".join(f"{short[t]} | " for t in tasks)
        + "FDM head | λ (eff.) | training s |",
        "|" + "---|" * (12 + len(tasks)),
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
        ),
    ):
        lam = _strategy(row["strategy"]).uses_latents
        name = _config_name(row) if lam else f"{row['strategy']} (no LAM)"
        per_task = "".join(
            f"{_pct(row['tasks'][t]['n_success'] / max(row['tasks'][t]['n_episodes'], 1)) if t in row['tasks'] else 'n/a'} | "
            for t in tasks
        )
        strength = f"{row['reg_weight']:g} ({row['effective_reg_strength']:.3g})" if lam else ""
        lines.append(
            f"| {name} | {row['strategy']} | {','.join(map(str, row['seeds']))} | {_num(-row['linear_probe'])} | {_num(-row['mlp_probe'])} | "
            f"{_num(row['ssim_gain'])} | {_num(row['mse_gain'])} | {_num(row['composite'])} | "
            f"{_pct(row['success'])} [{_pct(row['success_low'])}, {_pct(row['success_high'])}] | {per_task}"
            f"{row['fdm_head'] or '-'} | {strength or '-'} | {row['training_s']:.0f} |"
        )
    return lines


def _config_name(row: dict) -> str:
    norm = ", normalized" if row["normalize_latents"] is True else ""
    reduction = f", {row['recon_reduction']}-reduced" if row["recon_reduction"] not in ("mean", "") else ""
    return f"{row['paradigm']} ({row['paradigm_choice']}), {row['regularizer']}({row['reg_weight']:g}), d_z={row['latent_dim']}{reduction}{norm}"


def _paradigms(pooled: list[dict], figures: _Figures) -> list[str]:
    rows = _lam_rows(pooled)
    choices = sorted({(row["paradigm"], row["paradigm_choice"]) for row in rows})
    lines = ["## Q1: paradigms x integration strategies", ""]
    if len(choices) < 2:
        return lines + ["Fewer than two paradigms in this study: no comparison.", ""]
    kept, contexts, balanced = matched(rows, ("paradigm_choice",))
    strategies = _ordered(r["strategy"] for r in kept)
    table = {
        (c, s): _mean(r["success"] for r in kept if r["paradigm_choice"] == c[1] and r["strategy"] == s)
        for c in choices
        for s in strategies
    }
    overall = {c: _mean(table[c, s] for s in strategies) for c in choices}
    lines += [
        f"Mean success over {contexts} matched context(s) (the same regularizer, d_z, head, normalization"
        f"{'' if balanced else '; NOT balanced: no context holds every paradigm'}), {len(kept)} configurations.",
        "",
        "| paradigm | " + " | ".join(strategies) + " | mean | the paper's mean |",
        "|" + "---|" * (len(strategies) + 3),
    ]
    # A choice whose LAMs ran a stand-in (random-conv for DINOv2, OpenCV flow for RAFT) is not the
    # paper's method: it is named so in the table and left out of the comparison ("cannot say").
    stand_in = {c: _stand_in_note([r for r in kept if r["paradigm_choice"] == c[1]]) for c in choices}
    for choice in sorted(choices, key=lambda c: -overall[c] if _finite(overall[c]) else 0):
        label = choice[0]
        theirs = paper.PARADIGM_RANKING.get(label)
        shown = "-" if theirs is None else f"{theirs} (not compared: stand-in)" if stand_in[choice] else f"{theirs}"
        named = f"{label} ({choice[1]})" + (f", stand-in: {stand_in[choice]}" if stand_in[choice] else "")
        lines.append(
            f"| {named} | " + " | ".join(_pct(table[choice, s]) for s in strategies) + f" | {_pct(overall[choice])} | {shown} |"
        )
    left_out = {c[0]: stand_in[c] for c in choices if c[0] in paper.PARADIGM_RANKING and stand_in[c]}
    common = [c for c in choices if c[0] in paper.PARADIGM_RANKING and c[0] not in left_out and _finite(overall[c])]
    # Several choices may share a paper label (two flow backends): compare their mean.
    labels = sorted({c[0] for c in common})
    ours = [_mean(overall[c] for c in common if c[0] == label) for label in labels]
    theirs = [paper.PARADIGM_RANKING[label] for label in labels]
    rho = _spearman(ours, theirs)
    best = max(common, key=lambda c: overall[c])[0] if common else None
    paper_order = " > ".join(f"{name} {value:.4f}" for name, value in paper.PARADIGM_RANKING.items())
    lines += [
        "",
        f"The paper (d_z=64, λ=1e-6, mean over LIBERO, LIBERO-Plus, RoboTwin2.0 and five strategies): {paper_order}.",
        "",
    ]
    excluded = (
        " Left out, their cells ran a stand-in for the paper's component: "
        + "; ".join(f"{label} ({note})" for label, note in sorted(left_out.items()))
        + "."
        if left_out
        else ""
    )
    if len(labels) >= 3:
        text = f"Spearman ρ = {rho:.2f} between our and the paper's paradigm means over {len(labels)} paradigms ({', '.join(labels)}); our best is {best} (the paper's: LAPO); {len(kept)} configurations, {sum(r['cells'] for r in kept)} cells.{excluded}"
        lines.append(_agreement(rho > 0, text))
    else:
        text = (
            f"only {len(labels)} of our paradigms that run the paper's components are in its ranking ({', '.join(labels) or 'none'}); "
            f"a rank correlation needs 3.{excluded}"
        )
        lines.append(_agreement(None, text, "; ".join(sorted(set(left_out.values())))))
    for label, note in sorted(left_out.items()):
        claim = f"the paper ranks {label} at {paper.PARADIGM_RANKING[label]:.4f}; our {label} cells ran {note.replace(' for ', ' in place of ')}."
        lines += ["", f"{label}: " + _agreement(None, claim, note)]
    lines += ["", _stand_ins(kept), ""]
    plt = figures.plt
    theirs_map = paper.paradigm_strategy_means()
    shown_theirs = [c for c in choices if c[0] in theirs_map]
    figure, axes = plt.subplots(
        1, 2 if shown_theirs else 1, figsize=(5 + 4 * bool(shown_theirs), 0.5 * len(choices) + 2), squeeze=False
    )
    grid = np.array([[table[c, s] for s in strategies] for c in choices], dtype=float)
    _heatmap(axes[0][0], grid, [f"{c[0]} ({c[1]})" for c in choices], strategies, "ours: mean success")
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


def _strengths(pooled: list[dict], figures: _Figures) -> list[str]:
    rows = _lam_rows(pooled)
    lines = ["## Q2: regularizer x strength", ""]
    kept, contexts, balanced = matched(rows, ("regularizer", "reg_weight"))
    regularizers = sorted({row["regularizer"] for row in kept})
    if len({(r["regularizer"], r["reg_weight"]) for r in kept}) < 2:
        return lines + ["Only one regularizer setting in this study: no sweep.", ""]
    lines += [
        f"Mean over {contexts} matched context(s){'' if balanced else ' (NOT balanced)'}; λ as set, and in brackets its effective "
        "strength against a summed reconstruction error (the paper's ‖·‖²; see docs/lam.md, `recon_reduction`).",
        "",
        "| regularizer | λ (effective) | success | composite | SSIM gain | MSE gain | -Linear | -MLP | configurations |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    best_lines = []
    figure, axes = figures.plt.subplots(1, 2, figsize=(10, 3.6))
    for name in regularizers:
        weights = sorted({r["reg_weight"] for r in kept if r["regularizer"] == name})
        points = []
        for weight in weights:
            group = [r for r in kept if r["regularizer"] == name and r["reg_weight"] == weight]
            success, composite = _mean(r["success"] for r in group), _mean(r["composite"] for r in group)
            points.append((weight, success, composite))
            lines.append(
                f"| {name} | {weight:g} ({_mean(r['effective_reg_strength'] for r in group):.3g}) | {_pct(success)} | {_num(composite)} | "
                f"{_num(_mean(r['ssim_gain'] for r in group))} | {_num(_mean(r['mse_gain'] for r in group))} | "
                f"{_num(-_mean(r['linear_probe'] for r in group))} | {_num(-_mean(r['mlp_probe'] for r in group))} | {len(group)} |"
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
        if any(math.isclose(w, recommended) for w in weights):
            agrees = math.isclose(by_composite, recommended)
            text = f"{name}: our composite picks λ={by_composite:g} and our success peaks at λ={by_success:g}; the paper picks {recommended:g} by its composite ({len(weights)} strengths)."
        else:
            agrees = None
            text = f"{name}: our composite picks λ={by_composite:g} and success peaks at λ={by_success:g}; the paper's {recommended:g} is not in our sweep ({', '.join(f'{w:g}' for w in weights)})."
        best_lines.append(_agreement(agrees, text))
    for axis, title in zip(axes, ("success", "composite (SSIM + MSE gain - MLP - Linear)")):
        axis.set_xscale("log")
        axis.set_xlabel("λ_reg")
        axis.set_title(title, fontsize=10)
        axis.legend(fontsize=8)
    lines += [
        "",
        *(f"- {line}" for line in best_lines),
        "",
        _stand_ins(kept),
        "",
        figures.save(figure, "success_vs_lambda.png"),
        "",
    ]
    return lines


def _strategies(pooled: list[dict]) -> list[str]:
    rows = _lam_rows(pooled)
    lines = ["## Q3: integration strategies", ""]
    strategies = _ordered(r["strategy"] for r in rows)
    if len(strategies) < 2:
        return lines + ["Fewer than two integration strategies in this study: no ranking.", ""]
    kept, contexts, balanced = matched(rows, ("strategy",))
    ours = {s: _mean(r["success"] for r in kept if r["strategy"] == s) for s in strategies}
    theirs = paper.strategy_means()
    baselines = _ordered(r["strategy"] for r in pooled if not _strategy(r["strategy"]).uses_latents)
    lines += [
        f"Mean success over {contexts} matched LAM configuration(s){'' if balanced else ' (NOT balanced)'}.",
        "",
        "| strategy | ours | the paper (mean of Design I-II rows, 3 benchmarks) |",
        "|---|---|---|",
        *(
            f"| {_strategy(s).label} | {_pct(ours[s])} | {_num(theirs[s], 3) if s in theirs else '-'} |"
            for s in sorted(strategies, key=lambda s: -ours[s] if _finite(ours[s]) else 0)
        ),
        *(
            f"| {_strategy(s).label} (no latent actions) | {_pct(_mean(r['success'] for r in pooled if r['strategy'] == s))} | - |"
            for s in baselines
        ),
    ]
    best_family, *ranked = paper.FAMILY_RANKING
    families = {family: [s for s in strategies if _strategy(s).family == family] for family in paper.FAMILY_RANKING}
    checks: list[tuple[str, bool | None]] = []  # (what ours shows, whether it matches the paper)
    for higher, lower in zip(ranked, ranked[1:]):
        if families[higher] and families[lower]:
            high, low = (_mean(ours[s] for s in families[family]) for family in (higher, lower))
            sign = ">" if high > low else "=" if high == low else "<"
            checks.append((f"{higher} {sign} {lower}", None if high == low else high > low))
    members = families[best_family]
    if members and len(members) < len(strategies):
        best = max(strategies, key=lambda s: ours[s] if _finite(ours[s]) else -1)
        where = "in" if best in members else "outside"
        checks.append((f"our best is {best} ({where} the {best_family} family)", best in members))
    verdicts = [verdict for _, verdict in checks]
    agrees = None if not checks or None in verdicts else all(verdicts)
    rank = ""
    compared = [s for s in strategies if s in theirs]
    if len(compared) >= 3:
        rho = _spearman([ours[s] for s in compared], [theirs[s] for s in compared])
        rank = f"; Spearman ρ = {_num(rho, 2)} with the paper's strategy means over {len(compared)} strategies"
    text = f"the paper: {paper.strategy_finding()}. Ours: {'; '.join(t for t, _ in checks) or 'n/a'}{rank}; {len(kept)} configurations."
    lines += ["", _agreement(agrees, text), "", _stand_ins(kept), ""]
    return lines


def _proxies(pooled: list[dict], figures: _Figures) -> list[str]:
    subsets = _proxy_strategies()
    labels = [_strategy(s).label for s in subsets]
    pooled_name = "+".join(subsets)
    rows = [r for r in _lam_rows(pooled) if r["strategy"] in subsets]
    lines = ["## Q4: proxy metrics vs closed-loop success", ""]
    flagged = [r for r in rows if r["correlation"]]
    chosen = flagged or rows
    unnormalized = [r for r in chosen if r["normalize_latents"] is False]
    chosen = unnormalized or chosen
    configurations = {tuple(_hashable(r[k]) for k in LAM_KEYS) for r in chosen}
    lines += [
        f"Points: {len(configurations)} LAM configurations ({'the grids marked correlation = true' if flagged else 'every LAM configuration'}"
        f"{', unnormalized latents' if unnormalized else ''}) x their {' / '.join(labels)} policies. The paper: 29 configurations (AE; "
        "λ ∈ {1e-2, 1e-4, 1e-6, 1e-8} x {VAE, Sparsity, SIGReg, VQ}; the 4 recommended strengths; d_z ∈ {8, ..., 1024}); "
        f"{paper.PROXY_FINDING}. Intervals: {BOOTSTRAP_SAMPLES} bootstrap resamples of the points (95%).",
        "",
        "| proxy | policies | points | Pearson r [95% CI] | Spearman ρ [95% CI] |",
        "|---|---|---|---|---|",
    ]
    from latent_gym.metrics import pearson, spearman

    summary = []
    figure, axes = figures.plt.subplots(1, len(PROXY_SIGNS), figsize=(3.2 * len(PROXY_SIGNS), 3.2), squeeze=False)
    for (title, column, sign), axis in zip(PROXY_SIGNS, axes[0]):
        for subset in (*subsets, pooled_name):
            points = [(sign * r[column], r["success"]) for r in chosen if subset == pooled_name or r["strategy"] == subset]
            points = [p for p in points if _finite(p[0]) and _finite(p[1])]
            if len(points) < 3:
                lines.append(f"| {title} | {subset} | {len(points)} | n/a | n/a |")
                continue
            x, y = zip(*points)
            r, rho = pearson(x, y), spearman(x, y)
            r_low, r_high = bootstrap_interval(x, y, lambda a, b: _safe(pearson, a, b))
            rho_low, rho_high = bootstrap_interval(x, y, lambda a, b: _safe(spearman, a, b))
            lines.append(
                f"| {title} | {subset} | {len(points)} | {_num(r, 2)} [{_num(r_low, 2)}, {_num(r_high, 2)}] | {_num(rho, 2)} [{_num(rho_low, 2)}, {_num(rho_high, 2)}] |"
            )
            if subset == pooled_name:
                summary.append((title, r, rho))
                for strategy, marker in zip(subsets, "o^sDvP*"):
                    own = [
                        (sign * q[column], q["success"])
                        for q in chosen
                        if q["strategy"] == strategy and _finite(q[column]) and _finite(q["success"])
                    ]
                    if own:
                        axis.scatter(*zip(*own), marker=marker, label=strategy, alpha=0.8)
                axis.set_title(f"{title}\nr={_num(r, 2)}, ρ={_num(rho, 2)}", fontsize=9)
                axis.set_xlabel(title, fontsize=8)
                axis.set_ylabel("success", fontsize=8)
                axis.legend(fontsize=7)
    if summary:
        finite = [(t, r, rho) for t, r, rho in summary if _finite(r) and _finite(rho)]
        higher = sum(r > rho for _, r, rho in finite)
        text = (
            f"Pearson r exceeds Spearman ρ for {higher} of {len(finite)} proxies (pooled {'+'.join(labels)}); mean r = {_num(_mean(r for _, r, _ in finite), 2)}, "
            f"mean ρ = {_num(_mean(rho for _, _, rho in finite), 2)}; {len(configurations)} configurations, {sum(r['cells'] for r in chosen)} cells."
        )
        agrees = None if not finite else (higher > len(finite) / 2 and _mean(r for _, r, _ in finite) > 0)
        lines += ["", _agreement(agrees, text), ""]
        lines += [figures.save(figure, "proxy_vs_success.png"), ""]
    else:
        figures.plt.close(figure)
        lines += ["", _agreement(None, "fewer than 3 points per proxy."), ""]
    lines += [_stand_ins(chosen), ""]
    return lines


def _safe(function, x, y) -> float:
    try:
        return function(x, y)
    except ValueError:
        return float("nan")


def _latent_dims(pooled: list[dict], figures: _Figures) -> list[str]:
    rows = _lam_rows(pooled)
    lines = ["## Q5: latent action dimensionality", ""]
    dims = sorted({r["latent_dim"] for r in rows})
    if len(dims) < 2:
        return lines + ["Only one d_z in this study: no sweep.", ""]
    kept, contexts, balanced = matched(rows, ("latent_dim",))
    strategies = _ordered(r["strategy"] for r in kept)
    means = {d: _mean(r["success"] for r in kept if r["latent_dim"] == d) for d in dims}
    lines += [
        f"Mean over {contexts} matched context(s){'' if balanced else ' (NOT balanced)'}.",
        "",
        "| d_z | success | " + " | ".join(strategies) + " |",
        "|" + "---|" * (2 + len(strategies)),
    ]
    figure, axis = figures.plt.subplots(figsize=(5, 3.4))
    for d in dims:
        per = [_pct(_mean(r["success"] for r in kept if r["latent_dim"] == d and r["strategy"] == s)) for s in strategies]
        lines.append(f"| {d} | {_pct(means[d])} | " + " | ".join(per) + " |")
    for s in strategies:
        axis.plot(
            dims,
            [_mean(r["success"] for r in kept if r["latent_dim"] == d and r["strategy"] == s) for d in dims],
            marker="o",
            label=s,
        )
    axis.plot(dims, [means[d] for d in dims], marker="s", color="black", label="mean")
    axis.axvline(paper.DZ_OPTIMUM, color="red", linestyle="--", label="paper's optimum")
    axis.set_xscale("log", base=2)
    axis.set_xlabel("d_z")
    axis.set_ylabel("success")
    axis.legend(fontsize=8)
    best = max(dims, key=lambda d: means[d] if _finite(means[d]) else -1)
    text = f"our success peaks at d_z = {best} over {dims}; the paper's optimum is d_z = {paper.DZ_OPTIMUM} ({len(kept)} configurations)."
    agrees = (best == paper.DZ_OPTIMUM) if paper.DZ_OPTIMUM in dims else None
    lines += ["", _agreement(agrees, text), "", _stand_ins(kept), "", figures.save(figure, "success_vs_dz.png"), ""]
    return lines


def _normalization(pooled: list[dict], figures: _Figures) -> list[str]:
    subsets = _proxy_strategies()
    rows = [r for r in _lam_rows(pooled) if r["strategy"] in subsets]
    labels = " and ".join(_strategy(s).label for s in subsets)
    lines = [f"## Q5: latent normalization (unnormalized - normalized, mean of {labels})", ""]
    others = [k for k in CONFIG_KEYS if k not in ("normalize_latents", "strategy", "paradigm")]
    methods: dict[tuple, dict] = {}
    for row in rows:
        methods.setdefault(tuple(_hashable(row[k]) for k in others), {}).setdefault(row["normalize_latents"], []).append(row)
    gaps = []
    for groups in methods.values():
        if True in groups and False in groups:
            common = {r["strategy"] for r in groups[True]} & {r["strategy"] for r in groups[False]}
            raw = _mean(r["success"] for r in groups[False] if r["strategy"] in common)
            norm = _mean(r["success"] for r in groups[True] if r["strategy"] in common)
            gaps.append((_config_name({**groups[False][0], "normalize_latents": False}), raw - norm))
    if not gaps:
        return lines + ["No method was run both with and without latent normalization: no comparison.", ""]
    lines += ["| method | unnormalized - normalized |", "|---|---|", *(f"| {name} | {gap:+.3f} |" for name, gap in gaps)]
    better = sum(gap > 0 for _, gap in gaps)
    mean_gap = _mean(g for _, g in gaps)
    text = (
        f"unnormalized is better in {better} of {len(gaps)} methods (mean {mean_gap:+.4f}); the paper: "
        f"{paper.NORMALIZATION['better_unnormalized']} of {paper.NORMALIZATION['cases']} (mean {paper.NORMALIZATION['mean_gain']:+.4f})."
    )
    figure, axis = figures.plt.subplots(figsize=(6, 0.35 * len(gaps) + 1.5))
    axis.barh([n for n, _ in gaps], [g for _, g in gaps], color=["#4c72b0" if g > 0 else "#dd8452" for _, g in gaps])
    axis.axvline(0, color="black", linewidth=0.8)
    axis.set_xlabel("success: unnormalized - normalized")
    axis.tick_params(axis="y", labelsize=7)
    lines += [
        "",
        _agreement(better > len(gaps) / 2, text),
        "",
        _stand_ins(rows),
        "",
        figures.save(figure, "normalization.png"),
        "",
    ]
    return lines


def _fdm_heads(pooled: list[dict]) -> list[str]:
    rows = _lam_rows(pooled)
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
        "predicts the frame as the paper's decoder does, so only its gains compare with the paper's.",
        "",
        "| LAM | " + " | ".join(f"{h}: SSIM gain | {h}: MSE gain | {h}: success" for h in heads) + " |",
        "|" + "---|" * (1 + 3 * len(heads)),
    ]
    for key, groups in designs.items():
        if len(groups) < 2:
            continue
        cells = []
        for head in heads:
            group = groups.get(head, [])
            cells += [
                _num(_mean(r["ssim_gain"] for r in group)),
                _num(_mean(r["mse_gain"] for r in group)),
                _pct(_mean(r["success"] for r in group)),
            ]
        lines.append(f"| {key[0]} {key[1]}({key[2]:g}) d_z={key[3]} | " + " | ".join(cells) + " |")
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
    figures = _Figures(root / FIGURES_DIR)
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
        "## Cells",
        "",
        *_cells_table(pooled),
        "",
        "λ (eff.): the strength as set, then its effective strength against a summed reconstruction error.",
        "",
        *_paradigms(pooled, figures),
        *_strengths(pooled, figures),
        *_strategies(pooled),
        *_proxies(pooled, figures),
        *_latent_dims(pooled, figures),
        *_normalization(pooled, figures),
        *_fdm_heads(pooled),
        *_cost(plan, root),
    ]
    path = root / REPORT_FILE
    write_text(path, "\n".join(lines) + "\n")
    return path
