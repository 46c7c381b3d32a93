"""The report's analyses on study folders of made-up finished stages (nothing trained): every
section, its findings (paired comparisons with a three-valued verdict) and the findings table."""

import csv
import json

import pytest

from fakes.study import micro_spec
from latent_gym.study import build_plan, write_report
from latent_gym.study.cache import RECORD_FILE, stage_dir
from latent_gym.study.layout import write_plan

GRID = """
[[grids]]
name = "paradigms"
paradigm = ["lapo", "como", "cfd_ae+rgb"]
strategy = ["dap", "lap", "jap", "jap-lap", "scratch"]
normalize_latents = [false, true]

[[grids]]
name = "sweep"
correlation = true
regularizer = { ae = ["recommended"], vae = [1e-2, 1e-4, 1e-7] }
latent_dim = [8, 32]
fdm_head = ["gated", "plain"]
strategy = ["dap", "lap"]
"""


def _quality(cell) -> float:
    """Made-up LAM quality: LAPO > CoMo > dRGB, d_z 32 > the others, strong strengths worse."""
    value = {"lapo": 0.6, "como": 0.5, "cfd_ae": 0.4}[cell.paradigm.paradigm]
    value += 0.1 if cell.latent_dim == 32 else 0.0
    return value - 0.05 * {1e-2: 2, 1e-4: 1}.get(cell.regularizer.weight, 0)


def _success(cell) -> float:
    """Made-up success: the LAM's quality, LAP > DAP, JAP-LAP best, unnormalized > normalized."""
    if cell.paradigm is None:
        return 0.2
    value = _quality(cell) + {"dap": 0.0, "lap": 0.02, "jap": 0.03, "jap-lap": 0.05}[cell.strategy]
    return round(value - (0.01 if cell.normalize_latents else 0.0), 3)


def _finish(root, stage, result):
    folder = stage_dir(root, stage)
    folder.mkdir(parents=True)
    (folder / RECORD_FILE).write_text(json.dumps({**stage.to_dict(), "state": "done", "seconds": 2.0, "result": result}))


def _write_made_up(root, spec, success=_success, quality=_quality, como_encoder: str = "random_conv", episodes: int = 1000):
    """Finish every stage of ``spec``'s plan in ``root`` with made-up results (``success(cell)`` of
    ``episodes`` evaluation episodes, ``quality(cell)`` behind the proxies; CoMo's LAMs record
    ``como_encoder`` as their feature encoder: random_conv, the stand-in, or dinov2, the paper's),
    write the report and return it."""
    plan = build_plan(spec)
    write_plan(root, spec, plan)
    finished = set()
    for cell in plan.cells:
        rate = success(cell)
        for key in cell.stages.values():
            if key in finished:
                continue
            finished.add(key)
            stage = plan.stages[key]
            result = {}
            if stage.kind == "lam":
                result = {"components": {"feature_encoder": como_encoder} if cell.paradigm.paradigm == "como" else {}}
                result["loss_scale"] = {"effective_reg_strength": cell.regularizer.weight * 768}
            elif stage.kind == "score":
                value = quality(cell)
                result = {
                    "linear_probe": 0.5 - value / 2,
                    "mlp_probe": 0.4 - value / 2,
                    "ssim_gain": value,
                    "mse_gain": value**2,
                }
                result["composite"] = result["ssim_gain"] + result["mse_gain"] - result["mlp_probe"] - result["linear_probe"]
            elif stage.kind == "eval":
                n_success = round(episodes * rate)
                result = {
                    "overall": {
                        "pc_success": 100 * n_success / episodes,
                        "pc_success_ci95": [100 * rate - 3, 100 * rate + 3],
                        "n_success": n_success,
                        "n_episodes": episodes,
                        "avg_task_pc_success": 100 * n_success / episodes,
                    },
                    "per_task": {"fakes.envs:FakePixels-v0|default": {"n_success": n_success, "n_episodes": episodes}},
                }
            _finish(root, stage, result)
    write_report(root)
    return (root / "report.md").read_text()


def _made_up_study(root, como_encoder: str = "random_conv"):
    """A finished made-up study of the GRID (one seed) in ``root`` and its report."""
    spec = micro_spec(**{'[[grids]]\nname = "main"\ncorrelation = true': GRID})
    return root, _write_made_up(root, spec, como_encoder=como_encoder)


@pytest.fixture(scope="module")
def made_up(tmp_path_factory):
    return _made_up_study(tmp_path_factory.mktemp("made-up") / "study")


def test_every_section_compares_with_the_paper(made_up):
    root, report = made_up
    # Q1: CoMo's LAMs ran the random-conv stand-in, so the paper's claims about CoMo (DINOv2
    # features) get "cannot say", and LAPO and dRGB alone are too few for a rank correlation.
    assert (
        "- **paradigm ranking** (the paper's order: LAPO > dRGB): **cannot say (stand-in: random-conv for DINOv2)**: only 2 of "
        "our paradigms that run the paper's components are in its ranking (LAPO, dRGB)" in report
    )
    assert "- **LAPO - CoMo** (the paper: LAPO > CoMo): **cannot say (stand-in: random-conv for DINOv2)**" in report
    assert "| CoMo (como+dino), stand-in: random-conv for DINOv2 |" in report
    assert "0.7167 (not compared: stand-in)" in report
    assert "Spearman" not in report.split("## Q1")[1].split("## Q2")[0]
    # Q2: the composite peaks at 1e-7 for VAE, as the paper recommends; one seed and one LAM
    # context per strength pair: 4 units (2 heads x 2 d_z) cannot reach p <= 0.05.
    assert "vae: our composite picks λ=1e-07 and our success peaks at λ=1e-07; the paper picks 1e-07" in report
    assert "- **vae λ=1e-07 - λ=0.01** (the paper: its recommended λ=1e-07 is best for vae): **cannot say**" in report
    # Q3: LAP > DAP by 2 points in every LAM context that ran both (19 units of one seed, not only
    # the 3 LAMs that ran every strategy): a constant effect over enough units agrees.
    assert "- **LAP - DAP** (the paper: LAP > DAP): **agrees**: difference +2.0 points" in report
    assert "n = 19 units" in report.split("**LAP - DAP**")[1].split("\n")[0]
    assert "with 3 units p cannot go below 0.25" in report  # the JAP family ran in 3 LAMs only
    assert "Cells: random shift 4 px (NOT the paper's setting: it uses none)" in report
    # Q4: the 16 sweep configurations split into 4 tables of one d_z and one head.
    for group in ("d_z=8, gated head", "d_z=8, plain head", "d_z=32, gated head", "d_z=32, plain head"):
        assert f"### {group}: 4 configurations" in report
    assert "| SSIM gain | dap+lap | 8 |" in report
    # Q5: d_z 32 beats 8 by 10 points in each of the 8 LAM pairs (strength x head): agrees;
    # unnormalized beats normalized in every paradigm, but 3 units give no verdict.
    assert "- **d_z 32 - 8** (the paper: d_z = 32 is best): **agrees**: difference +10.0 points" in report
    assert "Unnormalized is better in 3 of 3 methods (mean +0.0100); the paper: 28 of 33" in report
    # The FDM heads, the stand-ins and the figures.
    assert "gated: SSIM gain" in report and "plain: SSIM gain" in report
    assert "feature_encoder=random_conv (stand-in for DINOv2)" in report
    for name in (
        "paradigm_strategy.png",
        "success_vs_lambda.png",
        "proxy_vs_success.png",
        "success_vs_dz.png",
        "normalization.png",
    ):
        assert (root / "figures" / name).is_file() and f"(figures/{name})" in report


def test_one_seed_has_the_wilson_interval_of_its_episodes(made_up):
    _, report = made_up
    cells = report.split("## Cells")[1].split("## Q1")[0]
    assert "| 0 | -0.1500 | -0.0500 | 0.7000 | 0.4900 | 0.9900 | 72.0% [69.1%, 74.7%] (1 seed: Wilson) | 72% |" in cells


def test_paradigms_with_the_real_components_are_ranked_against_the_paper(tmp_path):
    """The same cells with CoMo's LAMs on DINOv2: our LAPO > CoMo > dRGB is the paper's order, but
    an order of 3 items has p = 1/6 at best: cannot say."""
    _, report = _made_up_study(tmp_path / "study", como_encoder="dinov2")
    q1 = report.split("## Q1")[1].split("## Q2")[0]
    assert (
        "- **paradigm ranking** (the paper's order: LAPO > CoMo > dRGB): **cannot say**: Spearman rho = +1.00 over k = 3 items, "
        "permutation p = 0.167; 3 items alone cannot reach a verdict" in q1
    )
    assert "our best is LAPO" in q1
    assert "stand-in" not in q1


SEEDS_GRID = """
[[grids]]
name = "main"
correlation = true
latent_dim = [8, 32]
normalize_latents = [false, true]
strategy = ["dap", "lap"]
seed = [0, 1, 2, 3, 4, 5, 6, 7]
"""


def _seeded_success(cell) -> float:
    """8 training seeds with known effects: LAP 20 points above DAP (the paper's direction),
    normalized 20 points above unnormalized (against it), and d_z 32 = d_z 8 up to a seed's
    +-4 points, which cancel over the seeds (no effect)."""
    value = 0.3 + (0.2 if cell.strategy == "lap" else 0.0) + (0.2 if cell.normalize_latents else 0.0)
    wobble = 0.04 if cell.seed % 2 else -0.04
    return value + (wobble if cell.latent_dim == 32 else -wobble) + 0.01 * (cell.seed % 3)


@pytest.fixture(scope="module")
def seeded(tmp_path_factory):
    spec = micro_spec(**{'[[grids]]\nname = "main"\ncorrelation = true': SEEDS_GRID})
    return _write_made_up(tmp_path_factory.mktemp("seeded") / "study", spec, success=_seeded_success, episodes=100)


def _findings(report: str) -> dict[str, list[str]]:
    """The findings table: name -> its cells (section, name, tested, difference, CI, p, n, verdict, ...)."""
    table = report.split("## Findings")[1].split("## Cells")[0]
    rows = [line.strip("|").split(" | ") for line in table.splitlines() if line.startswith("| Q") or line.startswith("| FDM")]
    return {cells[1]: [cell.strip() for cell in cells] for cells in rows}


def test_a_known_effect_agrees_a_reversed_one_disagrees_and_none_cannot_say(seeded):
    # LAP - DAP: +20 points in each of 16 units (2 LAMs x 8 seeds): the paper's direction.
    assert "- **LAP - DAP** (the paper: LAP > DAP): **agrees**: difference +20.0 points" in seeded
    # Normalized +20 points: the interval excludes 0 against the paper.
    assert (
        "- **unnormalized - normalized** (the paper: unnormalized latents are better): **disagrees**: difference -20.0" in seeded
    )
    # d_z 32 - 8: +-8 points by seed, mean 0 over 8 units (the LAM pair x 8 seeds).
    assert "- **d_z 32 - 8** (the paper: d_z = 32 is best): **cannot say**: difference +0.0 points" in seeded
    assert "smallest detectable difference" in seeded.split("**d_z 32 - 8**")[1].splitlines()[0]


def test_the_findings_table_lists_every_finding_with_n_and_p(seeded):
    findings = _findings(seeded)
    assert set(findings) >= {"LAP - DAP", "unnormalized - normalized", "d_z 32 - 8"}
    expected = {
        "LAP - DAP": ("16", "agrees"),
        "unnormalized - normalized": ("16", "disagrees"),
        "d_z 32 - 8": ("8", "cannot say"),
    }
    for name, (n, verdict) in expected.items():
        section, _, tested, difference, interval, p, units, shown, effect, needed = findings[name]
        assert units == n and shown == f"**{verdict}**"
        assert (float(p) <= 0.05) == (verdict != "cannot say"), (name, p)
        assert difference.endswith("pts") and " to " in interval
    # The paper's own differences, and the units they would take at our spread.
    assert findings["LAP - DAP"][8] == "+1.1 pts" and int(findings["LAP - DAP"][9]) >= 6
    assert findings["unnormalized - normalized"][8] == "+1.1 pts"
    assert findings["d_z 32 - 8"][8] == "+2.2 pts"
    # Every finding line of a section is a row of the table.
    lines = [line for line in seeded.splitlines() if line.startswith("- **") and "** (" in line]
    assert len(lines) == len(findings) and all(line.split("**")[1] in findings for line in lines)


def test_pooled_success_resamples_seeds(seeded):
    """A configuration of 8 seeds: the mean over seeds with a cluster-bootstrap interval wider than
    the Wilson interval of its 800 episodes, and each seed's own success."""
    cells = seeded.split("## Cells")[1].split("## Q")[0]
    row = next(line for line in cells.splitlines() if "d_z=32 | lap |" in line and "normalized" not in line)
    assert "(1 seed: Wilson)" not in row
    assert " | 46% / 55% / 48% / 54% / 47% / 56% / 46% / 55% | " in row


CONTROLS_GRID = """
[[grids]]
name = "strategies"
strategy = ["scratch", "dap", "lap", "jap", "video-dap"]
seed = [0, 1, 2, 3, 4, 5]
random_shift = [0]

[[grids]]
name = "augmentation"
strategy = ["scratch", "dap"]
random_shift = [0, 4]
seed = [0, 1, 2, 3, 4, 5]
"""


def _controls_success(cell) -> float:
    """scratch < the video-pretraining control < DAP < LAP < JAP; the 4 px shift adds 10 points to
    DAP and nothing to scratch (+-2 points by seed, which cancel)."""
    value = {"scratch": 0.2, "video-dap": 0.3, "dap": 0.4, "lap": 0.45, "jap": 0.5}[cell.strategy] + 0.01 * (cell.seed % 3)
    if cell.random_shift == 4:
        value += 0.1 if cell.strategy == "dap" else (0.02 if cell.seed % 2 else -0.02)
    return value


def test_q3_states_the_shift_and_has_the_controls(tmp_path):
    spec = micro_spec(**{'[[grids]]\nname = "main"\ncorrelation = true': CONTROLS_GRID})
    report = _write_made_up(tmp_path / "study", spec, success=_controls_success, episodes=100)
    q3 = report.split("## Q3")[1].split("## Q4")[0]
    assert "Cells: random shift 0 px (the paper's setting: no augmentation)" in q3
    findings = _findings(report)
    # The video-pretraining control: latent actions help beyond pretraining on the same videos.
    control = findings["DAP - video-pretraining control"]
    assert control[2].startswith("control, not the paper's") and control[3] == "+10.0 pts" and control[7] == "**agrees**"
    assert findings["DAP - scratch"][3] == "+20.0 pts" and findings["DAP - scratch"][8] == "+14.5 pts"
    assert {"LAP - scratch", "JAP - scratch", "video-pretraining control - scratch"} <= set(findings)
    # The shift control, per strategy run with both settings.
    assert "### Control: random-shift augmentation" in q3
    assert findings["DAP: shift 4 - 0 px"][3] == "+10.0 pts" and findings["DAP: shift 4 - 0 px"][7] == "**agrees**"
    assert findings["scratch: shift 4 - 0 px"][3] == "+0.0 pts" and findings["scratch: shift 4 - 0 px"][7] == "**cannot say**"
    assert "LAP: shift 4 - 0 px" not in findings  # LAP ran without the shift only


def _proxy_rows(dim: int, head: str, proxies_of: dict[str, list[float]], success: list[float]) -> list[dict]:
    """Configuration rows (as ``by_configuration`` gives them) of VAE LAMs at one d_z and head, one per
    strength, with the given proxies (probes as losses: lower is better) and DAP / LAP success."""
    rows = []
    for i, value in enumerate(success):
        for strategy, offset in (("dap", 0.0), ("lap", 0.02)):
            rows.append(
                {
                    "strategy": strategy,
                    "paradigm": "LAPO",
                    "paradigm_choice": "lapo",
                    "regularizer": "vae",
                    "reg_weight": 10.0 ** -(i + 1),
                    "latent_dim": dim,
                    "fdm_head": head,
                    "recon_reduction": "mean",
                    "normalize_latents": False,
                    "random_shift": 0,
                    "correlation": True,
                    "components": "none",
                    "stand_ins": "",
                    **{column: values[i] for column, values in proxies_of.items()},
                    "composite": sum(values[i] for values in proxies_of.values()),
                    "success": value + offset,
                }
            )
    return rows


def _q4(tmp_path, rows):
    from latent_gym.study.report.common import _Figures
    from latent_gym.study.report.correlation import _proxies

    findings = []
    text = "\n".join(_proxies(rows, _Figures(tmp_path), findings))
    return text, {finding.name: finding for finding in findings}


# Success of 8 configurations, a reconstruction proxy that follows it and probes that do not.
SUCCESS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
FOLLOWS = [0.05, 0.22, 0.28, 0.41, 0.52, 0.58, 0.71, 0.79]
UNRELATED = [0.4, 0.1, 0.5, 0.2, 0.3, 0.6, 0.1, 0.4]


def test_q4_splits_by_d_z_and_head_and_tests_the_papers_two_comparisons(tmp_path):
    rows = _proxy_rows(
        32, "gated", {"ssim_gain": FOLLOWS, "mse_gain": FOLLOWS, "linear_probe": UNRELATED, "mlp_probe": UNRELATED}, SUCCESS
    )
    rows += _proxy_rows(
        8,
        "plain",
        {"ssim_gain": FOLLOWS[:3], "mse_gain": FOLLOWS[:3], "linear_probe": UNRELATED[:3], "mlp_probe": UNRELATED[:3]},
        SUCCESS[:3],
    )
    text, findings = _q4(tmp_path, rows)
    assert "d_z=8, plain head: 3 configuration(s), d_z=32, gated head: 8 configuration(s)" in text
    assert "### d_z=32, gated head: 8 configurations" in text and "### d_z=8, plain head: 3 configurations" in text
    assert "| SSIM gain | dap+lap | 16 |" in text and "| SSIM gain | dap | 8 |" in text and "| SSIM gain | dap | 3 |" in text
    group = "d_z=32, gated head, dap+lap"
    recon = findings[f"mean r of SSIM/MSE gain - mean r of the probes ({group})"]
    assert recon.verdict == "agrees" and recon.n == "8" and float(recon.p_value) <= 0.05
    for proxy in ("-Linear probe", "-MLP probe", "SSIM gain", "MSE gain", "Composite"):
        assert findings[f"{proxy}: Pearson r - Spearman ρ ({group})"].claim == "the paper: Pearson above Spearman"
    # 3 configurations: a table, but no verdict.
    small = findings["mean r of SSIM/MSE gain - mean r of the probes (d_z=8, plain head, dap+lap)"]
    assert small.verdict == "cannot say" and "fewer than 6 configurations give no verdict" in small.detail
    assert "r leaving one configuration out" in text and "(lowest without lapo vae(" in text


def test_q4_reconstruction_below_the_probes_disagrees(tmp_path):
    """The probes follow success and the reconstruction metrics do not: against the paper."""
    probes = [1 - v for v in FOLLOWS]  # losses: -probe follows success
    rows = _proxy_rows(
        32, "plain", {"ssim_gain": UNRELATED, "mse_gain": UNRELATED, "linear_probe": probes, "mlp_probe": probes}, SUCCESS
    )
    _, findings = _q4(tmp_path, rows)
    assert findings["mean r of SSIM/MSE gain - mean r of the probes (d_z=32, plain head, dap+lap)"].verdict == "disagrees"


def test_results_csv_has_a_row_per_cell(made_up):
    root, _ = made_up
    with open(root / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(json.loads((root / "plan.json").read_text())["cells"])
    lapo = next(row for row in rows if row["cell"] == "lapo.vae(1e-07).d32.gated.raw.lap.s0")
    assert float(lapo["success"]) == pytest.approx(0.72) and lapo["success[fakes.envs:FakePixels-v0|default]"] == "0.72"
    assert lapo["grids"] == "sweep" and lapo["correlation"] == "True" and lapo["fdm_head"] == "gated"
    assert next(row for row in rows if row["cell"] == "scratch.s0")["paradigm"] == ""
