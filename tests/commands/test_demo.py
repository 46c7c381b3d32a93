"""The main job runs end to end on a tiny budget, writes its outputs, reuses its stages and resumes."""

import json
import os

import numpy as np
import pytest

from latent_gym.cli import main
from latent_gym.pipeline import PipelineConfig

TINY = [
    "--episodes",
    "3",
    "--steps",
    "4",
    "--batch-size",
    "4",
    "--image-size",
    "32",
    "--latent-dim",
    "4",
    "--score-episodes",
    "2",
    "--no-progress",
]  # the in-loop probes hold out whole episodes: 2 at least


@pytest.mark.slow
def test_demo_runs_the_pipeline_and_writes_its_outputs(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), *TINY]) == 0
    printed = capsys.readouterr().out
    for name in (
        "summary.md",
        "predictions.png",
        "proxy_metrics.json",
        "env_loop_metrics.json",
        "decoder/model.safetensors",
        "decoder/config.json",
        "lam/model.safetensors",
        "lam/training_curve.png",
    ):
        assert (out / name).is_file(), name
    summary = (out / "summary.md").read_text()
    assert "| Checkpoint | Linear probe" in summary and "SSIM gain" in summary
    assert summary in printed
    assert (out / "predictions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    loop = json.loads((out / "env_loop_metrics.json").read_text())
    assert loop[0]["steps"] >= loop[0]["scored_steps"] > 0
    assert "linear_probe" in loop[-1]["probes"]

    # The folders the docs name are relative links into the stage cache.
    for name in ("data", "lam", "decoder", "env_loop_metrics.json"):
        assert (out / name).is_symlink() and os.readlink(out / name).startswith("stages/"), name

    # A rerun reuses every stage (none runs again) and prints the same tables from their records.
    attempts = {path: json.loads(path.read_text())["attempts"] for path in (out / "stages").glob("*/*/stage.json")}
    assert len(attempts) == 5
    assert main(["demo", "--out", str(out), *TINY]) == 0
    assert capsys.readouterr().out == printed
    assert {path: json.loads(path.read_text())["attempts"] for path in attempts} == attempts

    # Another decoder budget fits a new decoder on the same recording and LAM (their stages are reused).
    first_decoder = os.readlink(out / "decoder")
    assert main(["demo", "--out", str(out), *TINY, "--decoder-steps", "3"]) == 0
    assert {path: json.loads(path.read_text())["attempts"] for path in attempts} == attempts
    assert len(list((out / "stages" / "decoder").iterdir())) == 2 and os.readlink(out / "decoder") != first_decoder
    assert json.loads((out / "decoder" / "config.json").read_text())["extra"]["report"]["fit"]["steps"] == 3


def test_a_folder_of_an_older_demo_is_named_and_left_alone(tmp_path, capsys):
    out = tmp_path / "demo"
    (out / "data").mkdir(parents=True)
    assert main(["demo", "--out", str(out), *TINY]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "older latent-gym" in error[0] and str(out / "data") in error[0]
    assert sorted(p.name for p in out.iterdir()) == ["data"]


@pytest.mark.parametrize(
    "field, value",
    [("episodes", 1), ("steps", 0), ("image_size", -3), ("score_episodes", True), ("noise", -0.5), ("regularizer", "nope")],
)
def test_pipeline_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        PipelineConfig(**{field: value})


def test_a_bad_demo_flag_value_exits_2_with_one_line_and_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "1"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("latent-gym demo: error: ") and "episodes" in error[0]
    assert not out.exists()


@pytest.mark.parametrize("env_id", ["latent_gym/NoSuchTask-v0", "no_such_module:Task-v0"])
def test_a_demo_with_a_bad_env_exits_2_and_leaves_nothing(tmp_path, capsys, env_id):
    out = tmp_path / "demo"
    assert main(["demo", "--env", env_id, "--out", str(out), *TINY]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("latent-gym demo: error: ")
    assert not out.exists()


@pytest.mark.slow
def test_a_stop_in_lam_training_ends_the_demo_and_the_rerun_matches_an_uninterrupted_one(tmp_path, capsys, monkeypatch):
    from safetensors.numpy import load_file

    import latent_gym.training.trainer as trainer
    from fakes.signals import signal_at_call

    flags = [*TINY, "--decoder-steps", "20"]
    assert main(["demo", "--out", str(tmp_path / "whole"), *flags]) == 0
    capsys.readouterr()
    parts = tmp_path / "parts"
    signal_at_call(monkeypatch, trainer, "optimizer_step", 2)
    assert main(["demo", "--out", str(parts), *flags]) == 143
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        err[-1]
        == "latent-gym demo: LAM training at step 2 of 4 stopped by SIGTERM (its checkpoint is kept; rerun the same command to resume)"
    )
    assert not (parts / "decoder").exists() and not (parts / "summary.md").exists()  # nothing downstream
    monkeypatch.undo()
    assert main(["demo", "--out", str(parts), *flags]) == 0
    for name in ("lam", "decoder"):
        whole, resumed = load_file(tmp_path / "whole" / name / "model.safetensors"), load_file(parts / name / "model.safetensors")
        assert whole.keys() == resumed.keys()
        for key in whole:
            np.testing.assert_array_equal(whole[key], resumed[key], err_msg=f"{name}: {key}")


@pytest.mark.slow
def test_two_runs_on_one_machine_agree_to_the_last_digit(tmp_path, capsys):
    flags = [*TINY, "--decoder-steps", "20"]
    figures = []
    for name in ("first", "second"):
        assert main(["demo", "--out", str(tmp_path / name), *flags]) == 0
        proxy = json.loads((tmp_path / name / "proxy_metrics.json").read_text())["results"]
        (result,) = proxy.values()
        loop = json.loads((tmp_path / name / "env_loop_metrics.json").read_text())
        figures.append(({k: v for k, v in result.items() if k != "checkpoint"}, loop))
    assert figures[0] == figures[1]  # exact equality of every float, as docs/reliability.md says
    assert figures[0][0]["ssim_gain"] != 0.0
