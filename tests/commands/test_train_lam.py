"""`latent-gym train-lam` on a tiny recording: smoke run, resume, and bad input."""

import json
import os
import subprocess
import sys

import pytest

from fakes import write_square_recording
from latent_gym.cli import main

TINY = [
    "--paradigm",
    "lapo",
    "--regularizer",
    "vae",
    "--reg-weight",
    "1e-7",
    "--latent-dim",
    "4",
    "--lam.width",
    "8",
    "--lam.depth",
    "2",
    "--batch-size",
    "8",
    "--val-fraction",
    "0.2",
    "--val-samples",
    "10",
    "--num-threads",
    "1",
    "--no-progress",
]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return str(write_square_recording(tmp_path_factory.mktemp("cli") / "rec"))


def test_cli_smoke_run_with_progress_bar_then_resume(data, tmp_path):
    out = tmp_path / "run"
    args = [
        "train-lam",
        "--data",
        data,
        "--out",
        str(out),
        "--steps",
        "6",
        "--val-every",
        "3",
        "--log-every",
        "2",
        *[a for a in TINY if a != "--no-progress"],
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    finished = subprocess.run(
        [sys.executable, "-m", "latent_gym.cli", *args], capture_output=True, text=True, timeout=180, env=env
    )
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert "trained to step 6 (completed)" in finished.stdout
    assert "val ssim_gain" in finished.stdout and "val mse_gain" in finished.stdout
    assert "train-lam" in finished.stderr and "6/6" in finished.stderr  # tqdm bar
    for name in ("model.safetensors", "config.json", "metrics.jsonl", "training_curve.png"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["paradigm"] == "lapo" and saved["latent_dim"] == 4 and saved["image_size"] == 16

    # --resume needs nothing but the folder: the saved settings come back, --steps extends.
    assert main(["train-lam", "--out", str(out), "--resume", "--steps", "9", "--no-progress"]) == 0
    state = json.loads((out / "trainer_state.json").read_text())
    assert state["step"] == 9 and state["train_config"]["val_every"] == 3


def test_defaults_come_from_the_dataset_and_the_saved_run(data, tmp_path):
    from latent_gym.commands import train_lam

    config = train_lam.parse(["--data", data, "--out", str(tmp_path / "x"), "--seed", "3"], "latent-gym train-lam")
    assert config.lam.image_size == 16 and config.lam.seed == 3, "frame size of the recording, seed of the run"
    assert config.train.extra == {"argv": ["--data", data, "--out", str(tmp_path / "x"), "--seed", "3"]}
    assert train_lam.parse(["--data", data, "--out", "x", "--lam.image-size", "32"], "p").lam.image_size == 32
    out = tmp_path / "run"
    assert main(["train-lam", "--data", data, "--out", str(out), "--steps", "2", "--val-every", "2", *TINY]) == 0
    resumed = train_lam.parse(["--out", str(out), "--resume", "--steps", "5"], "latent-gym train-lam")
    assert resumed.train.steps == 5 and resumed.train.val_every == 2 and resumed.train.data == data
    assert resumed.lam.latent_dim == 4 and resumed.lam.width == 8 and resumed.train.progress


@pytest.mark.parametrize(
    "flags, problem",
    [
        (["--steps", "0"], "steps must be an int >= 1, got 0"),
        (["--lr", "-1"], "lr must be a finite number > 0, got -1.0"),
        (["--latent-dim", "0"], "latent_dim"),
        (["--lam.latent-dim", "0"], "latent_dim"),
        (["--paradigm", "lapox"], "lapox"),
        (["--batch-size", "5000"], "fewer than one batch"),
    ],
)
def test_bad_values_exit_2_with_one_line_naming_the_problem(data, tmp_path, capsys, flags, problem):
    code = main(["train-lam", "--data", data, "--out", str(tmp_path / "x"), *TINY, *flags])
    assert code == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("latent-gym train-lam: error: ") and problem in error[0]
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("flags", [["--offsets", "1", "x"], ["--steps", "many"], ["--lam.bogus", "3"], ["--lam-set", "width=8"]])
def test_malformed_flags_are_rejected_by_the_parser(data, tmp_path, capsys, flags):
    assert main(["train-lam", "--data", data, "--out", str(tmp_path / "x"), *flags]) == 2
    assert flags[0] in capsys.readouterr().err


def test_missing_data_and_missing_or_corrupt_checkpoint(data, tmp_path, capsys):
    assert main(["train-lam", "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "a")]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main(["train-lam", "--out", str(tmp_path / "empty"), "--resume"]) == 2
    assert "trainer_state.json is missing" in capsys.readouterr().err
    out = tmp_path / "run"
    assert main(["train-lam", "--data", data, "--out", str(out), "--steps", "2", *TINY]) == 0
    (out / "trainer_state.safetensors").write_bytes(b"not a safetensors file")
    assert main(["train-lam", "--out", str(out), "--resume", "--steps", "4"]) == 2
    assert "corrupt checkpoint" in capsys.readouterr().err
