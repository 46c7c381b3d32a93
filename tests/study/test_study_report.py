"""The report's analyses on a study folder of made-up finished stages (nothing trained): every
section, its comparison with the paper and its agreement line."""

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


def _made_up_study(root, como_encoder: str = "random_conv"):
    """A finished made-up study in ``root`` whose CoMo LAMs record ``como_encoder`` as their
    feature encoder (random_conv: the stand-in; dinov2: the paper's), and its report."""
    spec = micro_spec(**{'[[grids]]\nname = "main"\ncorrelation = true': GRID})
    plan = build_plan(spec)
    write_plan(root, spec, plan)
    finished = set()
    for cell in plan.cells:
        success = _success(cell)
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
                quality = _quality(cell)
                result = {
                    "linear_probe": 0.5 - quality / 2,
                    "mlp_probe": 0.4 - quality / 2,
                    "ssim_gain": quality,
                    "mse_gain": quality**2,
                }
                result["composite"] = result["ssim_gain"] + result["mse_gain"] - result["mlp_probe"] - result["linear_probe"]
            elif stage.kind == "eval":
                n = 1000
                result = {
                    "overall": {
                        "pc_success": 100 * success,
                        "pc_success_ci95": [100 * success - 3, 100 * success + 3],
                        "n_success": round(n * success),
                        "n_episodes": n,
                        "avg_task_pc_success": 100 * success,
                    },
                    "per_task": {"fakes.envs:FakePixels-v0|default": {"n_success": round(n * success), "n_episodes": n}},
                }
            _finish(root, stage, result)
    write_report(root)
    return root, (root / "report.md").read_text()


@pytest.fixture(scope="module")
def made_up(tmp_path_factory):
    return _made_up_study(tmp_path_factory.mktemp("made-up") / "study")


def test_every_section_compares_with_the_paper(made_up):
    root, report = made_up
    # Q1: CoMo's LAMs ran the random-conv stand-in, so the paper's claims about CoMo (DINOv2
    # features) get "cannot say", and LAPO and dRGB alone are too few for a rank correlation.
    assert (
        "Ours vs the paper: **cannot say (stand-in: random-conv for DINOv2)**: only 2 of our paradigms that run the "
        "paper's components are in its ranking (LAPO, dRGB)" in report
    )
    assert "CoMo: Ours vs the paper: **cannot say (stand-in: random-conv for DINOv2)**: the paper ranks CoMo at 0.7167" in report
    assert "| CoMo (como+dino), stand-in: random-conv for DINOv2 |" in report
    assert "0.7167 (not compared: stand-in)" in report
    assert "Spearman ρ" not in report.split("## Q1")[1].split("## Q2")[0]
    # Q2: the composite peaks at 1e-7 for VAE, as the paper recommends.
    assert "vae: our composite picks λ=1e-07 and our success peaks at λ=1e-07; the paper picks 1e-07" in report
    # Q3: LAP > DAP and the best strategy is in the JAP family.
    assert "Ours: LAP > DAP; our best is jap-lap (in the JAP family)" in report
    # Q4: 16 configurations (the sweep grid) x DAP/LAP, a correlation per proxy with intervals.
    assert "Points: 16 LAM configurations (the grids marked correlation = true, unnormalized latents)" in report
    assert "| SSIM gain | dap+lap | 32 |" in report
    # Q5: d_z 32 beats 8; unnormalized beats normalized for every paradigm.
    assert "our success peaks at d_z = 32" in report
    assert "unnormalized is better in 3 of 3 methods (mean +0.0100); the paper: 28 of 33" in report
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
    assert report.count("Ours vs the paper: **agrees**") >= 4


def test_paradigms_with_the_real_components_are_ranked_against_the_paper(tmp_path):
    """The same cells with CoMo's LAMs on DINOv2: our LAPO > CoMo > dRGB agrees with the paper's order."""
    _, report = _made_up_study(tmp_path / "study", como_encoder="dinov2")
    q1 = report.split("## Q1")[1].split("## Q2")[0]
    assert "Spearman ρ = 1.00 between our and the paper's paradigm means over 3 paradigms (CoMo, LAPO, dRGB)" in q1
    assert "our best is LAPO" in q1 and "Ours vs the paper: **agrees**" in q1
    assert "stand-in" not in q1


def test_results_csv_has_a_row_per_cell(made_up):
    root, _ = made_up
    with open(root / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(json.loads((root / "plan.json").read_text())["cells"])
    lapo = next(row for row in rows if row["cell"] == "lapo.vae(1e-07).d32.gated.raw.lap.s0")
    assert float(lapo["success"]) == pytest.approx(0.72) and lapo["success[fakes.envs:FakePixels-v0|default]"] == "0.72"
    assert lapo["grids"] == "sweep" and lapo["correlation"] == "True" and lapo["fdm_head"] == "gated"
    assert next(row for row in rows if row["cell"] == "scratch.s0")["paradigm"] == ""
