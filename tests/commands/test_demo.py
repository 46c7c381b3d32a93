"""The main job runs end to end on a tiny budget, writes its outputs and resumes."""

import json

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

    # A rerun resumes: the recorded episodes are kept, not collected again.
    episodes = sorted(p.name for p in (out / "data" / "episodes").iterdir())
    assert main(["demo", "--out", str(out), *TINY]) == 0
    assert "recorded 0 episode(s), 3 already present" in capsys.readouterr().out
    assert sorted(p.name for p in (out / "data" / "episodes").iterdir()) == episodes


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
