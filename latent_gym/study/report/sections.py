"""The report's table of the cells, Q1 (paradigms x integration strategies) and Q2 (regularizer x
strength): the LAM design axes that are not Q5's."""

from __future__ import annotations

import math

import numpy as np

from latent_gym.study import paper
from latent_gym.study.report.common import (
    _config_name,
    _Figures,
    _finite,
    _heatmap,
    _lam_mean,
    _lam_rows,
    _mean,
    _num,
    _ordered,
    _pct,
    _stand_in_note,
    _stand_ins,
    _strategy,
    matched,
)
from latent_gym.study.report.findings import Finding, _matched_units, _paired, _pooled_rate, _pooled_text, _ranking, _record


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
