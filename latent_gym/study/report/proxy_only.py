"""The report of a proxy-only study (a spec without ``[tasks]``): the LAM designs ranked by their
proxy metrics, how the proxies correlate with each other across the LAM configurations (there is
no closed-loop success to correlate them with), and the strength each regularizer's composite
picks (the paper's own selection rule)."""

from __future__ import annotations

import itertools

import numpy as np

from latent_gym.study import paper
from latent_gym.study.report.common import _config_name, _Figures, _finite, _hashable, _num, _statistics
from latent_gym.study.report.correlation import PROXY_SIGNS, _over_configurations, _pearson, _spearman
from latent_gym.study.table import LAM_KEYS

BASE_PROXIES = PROXY_SIGNS[:4]
"""-Linear, -MLP, SSIM gain, MSE gain: the composite is their sum, so it is left out of the pairs
(its correlation with its own terms says little)."""
NOT_ANSWERED = (
    "**What a proxy-only study cannot answer.** Q1 (paradigms), Q2 (strengths), Q3 (integration strategies) and Q5 (d_z, "
    "normalization) compare closed-loop success, and Q4 correlates the proxies with it; this study has no tasks to evaluate "
    "on, so it makes no finding about any of them. Its strategy, normalize_latents, random_shift and seed axes are ignored "
    "(no policy is trained): each LAM design is trained once and scored on the probe episodes."
)


def proxy_only_sections(rows: list[dict], figures: _Figures) -> list[str]:
    """The report's sections for ``rows``, one per LAM design (``table.cell_rows`` of a proxy-only study)."""
    return [
        NOT_ANSWERED,
        "",
        *_designs_table(rows),
        *_proxy_pairs(rows, figures),
        *_composite_picks([row for row in rows if _finite(row["composite"])]),
    ]


def _designs_table(rows: list[dict]) -> list[str]:
    lines = [
        "## LAM designs",
        "",
        "Each design's four proxy metrics on the held-out probe episodes and the composite (SSIM gain + MSE gain - MLP - Linear), "
        "best composite first; probes enter negated so that larger is better everywhere.",
        "",
        "| configuration | -Linear | -MLP | SSIM gain | MSE gain | composite | FDM head | λ (eff.) | training s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in sorted(rows, key=lambda r: -r["composite"] if _finite(r["composite"]) else np.inf):
        lines.append(
            f"| {_config_name(row)} | {_num(-row['linear_probe'])} | {_num(-row['mlp_probe'])} | {_num(row['ssim_gain'])} | "
            f"{_num(row['mse_gain'])} | {_num(row['composite'])} | {row['fdm_head']} | "
            f"{row['reg_weight']:g} ({row['effective_reg_strength']:.3g}) | {row['training_s']:.0f} |"
        )
    return [*lines, "", "n/a: not scored yet, or a LAM without an FDM (CFD-AE), which has probes but no gains.", ""]


def _proxy_pairs(rows: list[dict], figures: _Figures) -> list[str]:
    flagged = [row for row in rows if row["correlation"]]
    chosen = flagged or rows
    groups: dict[tuple, list[dict]] = {}
    for row in chosen:
        groups.setdefault((row["latent_dim"], row["fdm_head"]), []).append(row)
    lines = [
        "## Proxy vs proxy",
        "",
        f"Points: LAM configurations ({'the grids marked correlation = true' if flagged else 'every LAM configuration'}), "
        "within one d_z and FDM head as the paper compares proxies (the gated head raises the reconstruction gains); this "
        "study has "
        + ", ".join(f"d_z={d}, {h} head: {len(groups[d, h])} configuration(s)" for d, h in sorted(groups))
        + ". A pair needs 3 configurations with both proxies (LAMs without an FDM have no gains). Intervals: "
        f"{_statistics().RESAMPLES} bootstrap resamples of the configurations (95%); from fewer than 6 configurations "
        "a bootstrap has few distinct resamples, so read them as the spread of the points, not as a test. Two proxies that agree across "
        "designs rank them alike; which of them predicts success (the paper: "
        f"{paper.RECONSTRUCTION_FINDING}) needs closed-loop evaluation and is not tested here.",
        "",
    ]
    pairs = list(itertools.combinations(BASE_PROXIES, 2))
    tables = []
    for (dim, head), members in sorted(groups.items()):
        table = []
        for first, second in pairs:
            both = [row for row in members if _finite(row[first[1]]) and _finite(row[second[1]])]
            if len(both) >= 3:
                # (configurations, 1): one point per configuration, as the bootstrap resamples them
                x = np.array([[first[2] * row[first[1]]] for row in both])
                y = np.array([[second[2] * row[second[1]]] for row in both])
                table.append((first[0], second[0], x, y))
        if table:
            tables.append((f"d_z={dim}, {head} head", table))
    if not tables:
        return [*lines, "No d_z and head with 3 or more configurations scored on two proxies: no correlation.", ""]
    figure, axes = figures.plt.subplots(len(tables), len(pairs), figsize=(2.8 * len(pairs), 2.8 * len(tables)), squeeze=False)
    for (group, table), axis_row in zip(tables, axes):
        lines += [
            f"### {group}",
            "",
            "| proxy | proxy | configurations | Pearson r [95% CI] | Spearman ρ [95% CI] |",
            "|---|---|---|---|---|",
        ]
        for (first, second, x, y), axis in zip(table, axis_row):
            r, r_low, r_high, _ = _over_configurations(x, y, _pearson)
            rho, rho_low, rho_high, _ = _over_configurations(x, y, _spearman)
            lines.append(
                f"| {first} | {second} | {len(x)} | {_num(r, 2)} [{_num(r_low, 2)}, {_num(r_high, 2)}] | "
                f"{_num(rho, 2)} [{_num(rho_low, 2)}, {_num(rho_high, 2)}] |"
            )
            axis.scatter(x[:, 0], y[:, 0])
            axis.set_xlabel(first, fontsize=8)
            axis.set_ylabel(second, fontsize=8)
            axis.set_title(f"{group}: r={_num(r, 2)}", fontsize=8)
        for axis in axis_row[len(table) :]:
            axis.set_visible(False)
        lines.append("")
    return [*lines, figures.save(figure, "proxy_vs_proxy.png"), ""]


def _composite_picks(rows: list[dict]) -> list[str]:
    """Per regularizer and LAM context (the other design keys), the strength with the best composite."""
    contexts: dict[tuple, list[dict]] = {}
    for row in rows:
        key = tuple(_hashable(row[k]) for k in LAM_KEYS if k != "reg_weight")
        contexts.setdefault(key, []).append(row)
    picks = []
    for members in contexts.values():
        if len({row["reg_weight"] for row in members}) < 2:
            continue
        first, best = members[0], max(members, key=lambda row: row["composite"])
        recommended = paper.RECOMMENDED_STRENGTHS.get(first["regularizer"])
        theirs = f"; the paper recommends {recommended:g}" if recommended is not None else ""
        scores = ", ".join(
            f"λ={row['reg_weight']:g}: {_num(row['composite'], 3)}" for row in sorted(members, key=lambda r: r["reg_weight"])
        )
        picks.append(
            f"- {first['paradigm']} ({first['paradigm_choice']}), {first['regularizer']}, d_z={first['latent_dim']}, "
            f"{first['fdm_head']} head: composite {scores}; it picks λ={best['reg_weight']:g}{theirs}."
        )
    lines = ["## Strengths the composite picks", ""]
    if not picks:
        return [*lines, "No regularizer ran at two or more strengths in one LAM context: no pick.", ""]
    return [
        *lines,
        "The paper selects each regularizer's strength by this composite; a point estimate over one LAM per strength, no interval.",
        "",
        *picks,
        "",
    ]
