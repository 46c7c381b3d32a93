"""Q3: the integration strategies against the paper's families and order, the baselines without a
LAM (scratch, the video-pretraining control), and the random-shift augmentation control."""

from __future__ import annotations

from latent_gym.study import paper
from latent_gym.study.report.common import (
    PAPER_SHIFT,
    _baseline_rows,
    _finite,
    _lam_rows,
    _num,
    _ordered,
    _paper_shift_rows,
    _shift_text,
    _stand_ins,
    _strategy,
    matched,
)
from latent_gym.study.report.findings import (
    BASELINE_MATCH,
    UNITS,
    Finding,
    _matched_units,
    _paired,
    _pooled_rate,
    _pooled_text,
    _ranking,
    _record,
)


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
        # Every LAM context that ran both families is a unit (not only those that ran every strategy).
        a, b = _matched_units(lam_rows, "strategy", families[higher], families[lower])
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
