"""`latent-gym score` end to end on a tiny recording and tiny real LAM checkpoints."""

import json
import math

import numpy as np
import pytest

from fakes import PatchEnv
from latent_gym.cli import main
from latent_gym.wrappers import RecordFramePairs


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """10 episodes of 6 steps of the 20x20 patch env, random actions (some zero)."""
    path = tmp_path_factory.mktemp("data") / "patch"
    env = RecordFramePairs(PatchEnv(episode_length=6), path)
    for seed in range(10):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for step in range(6):
            action = np.zeros(2, np.float32) if step % 3 == 0 else rng.uniform(-1, 1, 2).astype(np.float32)
            env.step(action)
    env.close()
    return path


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Two untrained tiny LAMs (an IDM-FDM one and a CFD-AE one without FDM) at 16x16."""
    from latent_gym.lam import LAMConfig, build, save

    root = tmp_path_factory.mktemp("lams")
    saved = {}
    for paradigm in ("lapo", "cfd_ae"):
        model = build(LAMConfig(paradigm=paradigm, regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2))
        saved[paradigm] = str(save(model, root / paradigm))
    return saved


def test_scores_several_checkpoints_into_a_table_and_json(recording, checkpoints, tmp_path, capsys):
    out = tmp_path / "scores.json"
    code = main(
        [
            "score",
            "--lam",
            checkpoints["lapo"],
            checkpoints["cfd_ae"],
            "--data",
            str(recording),
            "--json",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    table = capsys.readouterr().out
    lines = table.strip().splitlines()
    assert lines[0].startswith("| Checkpoint | Linear probe") and len(lines) == 4
    document = json.loads(out.read_text())
    lapo, cfd = document["results"][checkpoints["lapo"]], document["results"][checkpoints["cfd_ae"]]
    # 10 episodes, 1 held out: 6 held-out transitions, 54 for the probes.
    assert lapo["val_pairs"] == 6 and lapo["train_pairs"] == 54
    assert lapo["identical_frame_pairs"] >= 1, "zero actions leave the frame unchanged"
    for key in ("linear_probe", "mlp_probe", "ssim_gain", "mse_gain", "composite"):
        assert math.isfinite(lapo[key])
    assert lapo["composite"] == pytest.approx(lapo["ssim_gain"] + lapo["mse_gain"] - lapo["mlp_probe"] - lapo["linear_probe"])
    assert cfd["ssim_gain"] is None and cfd["composite"] is None and math.isfinite(cfd["linear_probe"])
    assert "n/a" in lines[3] and f"{lapo['linear_probe']:.4f}" in lines[2]


def test_max_pairs_caps_both_splits(recording, checkpoints, tmp_path):
    out = tmp_path / "capped.json"
    assert (
        main(
            [
                "score",
                "--lam",
                checkpoints["lapo"],
                "--data",
                str(recording),
                "--json",
                str(out),
                "--max-pairs",
                "5",
                "--no-progress",
            ]
        )
        == 0
    )
    result = json.loads(out.read_text())["results"][checkpoints["lapo"]]
    assert result["train_pairs"] == 5 and result["val_pairs"] == 5


def test_rerun_reuses_scored_checkpoints(recording, checkpoints, tmp_path, capsys, monkeypatch):
    out = tmp_path / "scores.json"
    args = ["score", "--lam", checkpoints["lapo"], "--data", str(recording), "--json", str(out), "--no-progress"]
    assert main(args) == 0
    first = capsys.readouterr().out

    import latent_gym.lam

    def refuse(*_, **__):
        raise AssertionError("a scored checkpoint was loaded again")

    monkeypatch.setattr(latent_gym.lam, "load", refuse)
    assert main(args) == 0
    assert capsys.readouterr().out == first


def test_bad_inputs_are_reported(recording, checkpoints, tmp_path, capsys):
    assert main(["score", "--lam", str(tmp_path / "missing"), "--data", str(recording), "--no-progress"]) == 2
    assert "checkpoint folder(s) not found" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text("{not json")
    assert main(["score", "--lam", str(broken), "--data", str(recording), "--no-progress"]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["score", "--lam", checkpoints["lapo"], "--data", str(tmp_path / "nothing"), "--no-progress"]) == 2
    assert "dataset not found" in capsys.readouterr().err
    assert main(["score", "--lam", checkpoints["lapo"], "--data", str(recording), "--val-fraction", "1.5"]) == 2
    assert "val_fraction must be in (0, 1), got 1.5" in capsys.readouterr().err


def test_the_table_leads_with_pooled_gains_and_names_the_frozen_components(recording, checkpoints, tmp_path, capsys):
    import warnings

    from latent_gym.lam import LAMConfig, build, save
    from latent_gym.lam.deltas import StandInWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StandInWarning)
        como = str(
            save(
                build(LAMConfig(paradigm="como", regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2)),
                tmp_path / "como",
            )
        )
    out = tmp_path / "scores.json"
    assert main(["score", "--lam", checkpoints["lapo"], como, "--data", str(recording), "--json", str(out), "--no-progress"]) == 0
    header, _, lapo_row, como_row = capsys.readouterr().out.strip().splitlines()
    titles = [cell.strip() for cell in header.strip("|").split("|")]
    assert titles[3:7] == ["SSIM gain ↑", "SSIM gain per-pair mean / median", "MSE gain ↑", "MSE gain per-pair mean / median"]
    assert titles[-1] == "Frozen components"
    assert como_row.rstrip(" |").endswith("feature_encoder=random_conv (stand-in for DINOv2)")
    assert lapo_row.rstrip(" |").endswith("none")
    results = json.loads(out.read_text())["results"]
    lapo = results[checkpoints["lapo"]]
    assert results[como]["components"] == {"feature_encoder": "random_conv"} and lapo["components"] == {}
    for name in ("ssim_gain", "mse_gain"):
        assert math.isfinite(lapo[f"{name}_mean"]) and math.isfinite(lapo[f"{name}_median"])
        assert f"| {lapo[name]:.4f} | {lapo[name + '_mean']:.4f} / {lapo[name + '_median']:.4f} |" in lapo_row
