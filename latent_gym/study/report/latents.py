"""Q5: the latent actions' dimensionality d_z and their normalization; and the FDM output head
(gated against plain), a comparison of ours beyond the paper."""

from __future__ import annotations

from latent_gym.study import paper
from latent_gym.study.report.common import (
    _config_name,
    _context,
    _Figures,
    _hashable,
    _lam_mean,
    _lam_rows,
    _mean,
    _num,
    _ordered,
    _pct,
    _proxy_strategies,
    _stand_ins,
    _strategy,
    matched,
)
from latent_gym.study.report.findings import Finding, _matched_units, _paired, _pooled_rate, _pooled_text, _record
from latent_gym.study.table import LAM_KEYS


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
