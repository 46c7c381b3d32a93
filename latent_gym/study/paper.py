"""The paper's numbers the report sets beside ours ("What Matters for Latent Actions in Robot
Learning": Table main_results, the Q1-Q5 findings), with where each comes from."""

from __future__ import annotations

BENCHMARKS = ("LIBERO", "LIBERO-Plus", "RoboTwin2.0")

# Table main_results: success per benchmark, per column (a strategy's ``paper_column``, see columns()).
DESIGN_I = {
    "RAFT": ((0.676, 0.714, 0.838, 0.836, 0.837), (0.310, 0.359, 0.340, 0.346, 0.356), (0.785, 0.773, 0.825, 0.831, 0.815)),
    "SEA-RAFT": ((0.673, 0.764, 0.847, 0.868, 0.858), (0.289, 0.339, 0.336, 0.315, 0.351), (0.787, 0.804, 0.769, 0.820, 0.833)),
    "dRGB": ((0.853, 0.860, 0.899, 0.894, 0.896), (0.352, 0.382, 0.397, 0.388, 0.413), (0.795, 0.809, 0.834, 0.856, 0.830)),
    "dDINO": ((0.933, 0.923, 0.913, 0.920, 0.918), (0.458, 0.488, 0.396, 0.408, 0.402), (0.855, 0.846, 0.817, 0.813, 0.837)),
    "CoMo": ((0.907, 0.912, 0.910, 0.903, 0.908), (0.372, 0.399, 0.405, 0.414, 0.396), (0.811, 0.862, 0.858, 0.838, 0.858)),
    "LAOF": ((0.889, 0.874, 0.895, 0.889, 0.892), (0.325, 0.285, 0.387, 0.377, 0.395), (0.848, 0.810, 0.812, 0.843, 0.836)),
    "LAPO": ((0.928, 0.919, 0.907, 0.898, 0.900), (0.397, 0.430, 0.449, 0.452, 0.455), (0.862, 0.845, 0.830, 0.862, 0.856)),
}
"""Design I (paradigms; d_z = 64, lambda_reg = 1e-6)."""
DESIGN_II = {
    "vae": ((0.921, 0.913, 0.905, 0.904, 0.906), (0.452, 0.463, 0.400, 0.424, 0.425), (0.838, 0.875, 0.860, 0.870, 0.852)),
    "sparsity": ((0.920, 0.915, 0.913, 0.915, 0.916), (0.471, 0.501, 0.459, 0.451, 0.461), (0.822, 0.844, 0.795, 0.848, 0.846)),
    "sigreg": ((0.910, 0.909, 0.902, 0.909, 0.913), (0.481, 0.478, 0.462, 0.442, 0.469), (0.817, 0.847, 0.829, 0.865, 0.849)),
    "ae": ((0.928, 0.925, 0.901, 0.906, 0.904), (0.440, 0.455, 0.436, 0.449, 0.447), (0.828, 0.844, 0.859, 0.873, 0.856)),
    "vq": ((0.920, 0.910, 0.905, 0.907, 0.909), (0.537, 0.534, 0.494, 0.498, 0.522), (0.811, 0.799, 0.830, 0.821, 0.845)),
}
"""Design II (LAPO, d_z = 64, each regularizer at its recommended strength)."""

PARADIGM_RANKING = {
    "LAPO": 0.7327,
    "dDINO": 0.7280,
    "CoMo": 0.7167,
    "dRGB": 0.6973,
    "LAOF": 0.6907,
    "SEA-RAFT": 0.6433,
    "RAFT": 0.6427,
}
"""The paradigm ranking as the paper's text quotes it (Q1: mean over benchmarks and strategies of Table main_results)."""
RECOMMENDED_STRENGTHS = {"vae": 1e-7, "sparsity": 1e-5, "sigreg": 1e-3, "vq": 1.0}
"""The strengths the paper selects with the composite SSIM gain + MSE gain - MLP - Linear."""
SWEEP_STRENGTHS = (1e-2, 1e-4, 1e-6, 1e-8)
"""The strengths of the correlation grid (with AE and the four recommended: 21 configurations)."""
DZ_SWEEP = (8, 16, 32, 64, 128, 256, 512, 1024)
"""The d_z sweep (8 more configurations: 29 in all)."""
DZ_OPTIMUM = 32
NORMALIZATION = {"better_unnormalized": 28, "cases": 33, "mean_gain": 0.0115}
"""Unnormalized minus normalized success, averaged over DAP and LAP, per method and benchmark (Q5's text, Fig. denorm)."""
FAMILY_RANKING = ("JAP", "LAP", "DAP")
"""The paper's finding on strategies (``Strategy.family``): the JAP family is best, and LAP beats DAP."""
PROXY_FINDING = "Pearson r is consistently high while Spearman rho is noticeably lower (coarse screening, not fine ranking)"
RECONSTRUCTION_FINDING = "the reconstruction metrics (SSIM gain, MSE gain) correlate more strongly with success than the probes"
"""Q4, the paragraph after the correlation analysis; the paper also recommends comparing proxies within one d_z."""

# The paper's own effect sizes (success differences, fractions) for the report's "units it would take".
DZ_32_VS_8 = {"LIBERO-Plus": 0.516 - 0.526, "RoboTwin2.0": 0.856 - 0.802}
"""Success at d_z = 32 minus d_z = 8 where Q5's text quotes both (mean of DAP and LAP); LIBERO gives only d_z 16 and 32,
and no benchmark's text quotes d_z = 128."""
REAL_WORLD = {"latent_tuned": (317, 400), "original": (259, 400)}
"""Real-World Experiments: successes / rollouts of OpenVLA-OFT with a DAP head on the latent-action-tuned backbone and on
the original one (+14.5 points). The paper has no from-scratch row: this is its only "latent pretraining vs none" number."""


def mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def columns() -> dict[str, int]:
    """Strategy -> its column in Table main_results (each says its ``paper_column``), in column order."""
    from latent_gym.policies.strategies import STRATEGIES

    return dict(sorted(((s.name, s.paper_column) for s in STRATEGIES if s.paper_column is not None), key=lambda item: item[1]))


def family_labels(family: str) -> list[str]:
    """The labels of the paper's strategies in ``family``."""
    from latent_gym.policies.strategies import STRATEGIES

    return [STRATEGIES[name].label for name in columns() if STRATEGIES[name].family == family]


def strategy_finding() -> str:
    """FAMILY_RANKING in words (``the JAP family (JAP, JAP-DAP, JAP-LAP) is best, and LAP beats DAP``)."""
    best, *rest = FAMILY_RANKING
    return f"the {best} family ({', '.join(family_labels(best))}) is best, and {' beats '.join(rest)}"


def strategy_ranking() -> str:
    """FAMILY_RANKING as a ranking (``JAP family (JAP, JAP-DAP, JAP-LAP) > LAP > DAP``)."""
    best, *rest = FAMILY_RANKING
    return " > ".join([f"{best} family ({', '.join(family_labels(best))})", *rest])


def paradigm_strategy_means() -> dict[str, dict[str, float]]:
    """Paradigm -> strategy -> the mean over the three benchmarks (the paper's action-head heatmap)."""
    return {name: {s: mean(row[i] for row in rows) for s, i in columns().items()} for name, rows in DESIGN_I.items()}


def strategy_means() -> dict[str, float]:
    """Strategy -> mean success over every Design I and II row and benchmark."""
    rows = [row for table in (DESIGN_I, DESIGN_II) for benchmark_rows in table.values() for row in benchmark_rows]
    return {s: mean(row[i] for row in rows) for s, i in columns().items()}


def family_mean(strategies) -> float:
    """The mean of :func:`strategy_means` over ``strategies`` (a family's members, as a study has them)."""
    means = strategy_means()
    return mean(means[s] for s in strategies)


def real_world_gain() -> float:
    """Latent-tuned minus original success in the real-world experiment (0.145)."""
    (tuned, n_tuned), (original, n_original) = REAL_WORLD["latent_tuned"], REAL_WORLD["original"]
    return tuned / n_tuned - original / n_original


def dz_32_vs_8() -> float:
    """d_z = 32 minus d_z = 8, the mean of the two benchmarks Q5's text quotes (+0.022)."""
    return mean(DZ_32_VS_8.values())
