"""Q4: proxy metrics against closed-loop success: the points of each LAM configuration, Pearson's
r and Spearman's rho bootstrapped over configurations, and the paper's two comparisons (Pearson
above Spearman, reconstruction metrics above probes)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

from latent_gym.study import paper
from latent_gym.study.report.common import (
    _Figures,
    _finite,
    _hashable,
    _lam_rows,
    _num,
    _paper_shift_rows,
    _proxy_strategies,
    _shift_text,
    _stand_ins,
    _statistics,
    _strategy,
)
from latent_gym.study.report.findings import Finding, _record
from latent_gym.study.table import LAM_KEYS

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
