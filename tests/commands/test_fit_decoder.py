"""`latent-gym fit-decoder` end to end on a tiny recording and a tiny real LAM checkpoint."""

import json

import numpy as np
import pytest

from fakes import PatchEnv
from latent_gym.cli import main
from latent_gym.decoders import load_decoder
from latent_gym.wrappers import RecordFramePairs


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """8 episodes of 6 random steps of the 20x20 patch env."""
    path = tmp_path_factory.mktemp("data") / "patch"
    env = RecordFramePairs(PatchEnv(episode_length=6), path)
    rng = np.random.default_rng(0)
    for seed in range(8):
        env.reset(seed=seed)
        for _ in range(6):
            env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    env.close()
    return path


@pytest.fixture(scope="module")
def lam_dir(tmp_path_factory):
    from latent_gym.lam import LAMConfig, build, save

    model = build(LAMConfig(paradigm="lapo", regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2))
    return str(save(model, tmp_path_factory.mktemp("lam") / "lapo"))


@pytest.mark.parametrize(
    "extra",
    [["--kind", "linear"], ["--kind", "mlp", "--hidden-sizes", "16", "16", "--condition-on-obs", "--obs-image-size", "16"]],
)
def test_fits_reports_held_out_error_and_writes_a_loadable_decoder(recording, lam_dir, tmp_path, capsys, extra):
    out = tmp_path / "decoder"
    args = [
        "fit-decoder",
        "--lam",
        lam_dir,
        "--data",
        str(recording),
        "--out",
        str(out),
        "--steps",
        "20",
        "--batch-size",
        "16",
        "--val-fraction",
        "0.25",
        "--num-threads",
        "1",
        "--no-progress",
        *extra,
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "| val | 12 |" in printed and "| train | 36 |" in printed  # 2 of 8 six-step episodes held out
    report = json.loads((out / "config.json").read_text())["extra"]["report"]
    assert report["episodes"] == {"train": 6, "val": 2}
    assert len(report["val"]["mse_per_dim"]) == 2 and np.isfinite(report["val"]["mse"])
    decoder = load_decoder(out)
    assert decoder.latent_dim == 4 and decoder.action_dim == 2 and decoder.config.kind == extra[1]
    assert decoder.condition_on_obs == ("--condition-on-obs" in extra)


def _fit(lam, data, out, *extra) -> list[str]:
    return ["fit-decoder", "--lam", str(lam), "--data", str(data), "--out", str(out), "--steps", "2", "--no-progress", *extra]


def _corrupt_lam(lam_dir, tmp_path):
    import shutil

    broken = tmp_path / "broken_lam"
    shutil.copytree(lam_dir, broken)
    (broken / "model.safetensors").write_bytes(b"not safetensors")
    return broken


def _truncated_recording(recording, tmp_path):
    import shutil

    truncated = tmp_path / "truncated"
    shutil.copytree(recording, truncated)
    for episode in (truncated / "episodes").iterdir():
        for file in episode.iterdir():
            if file.suffix in (".h5", ".hdf5"):
                file.write_bytes(file.read_bytes()[:100])
    return truncated


def _empty_recording(recording, tmp_path):
    import shutil

    empty = tmp_path / "empty"
    shutil.copytree(recording, empty)
    shutil.rmtree(empty / "episodes")
    return empty


@pytest.mark.parametrize(
    "case, problem",
    [
        ("missing LAM", "--lam 'nowhere' does not exist"),
        ("corrupt LAM", "corrupt"),
        ("unknown env", "Nope"),
        ("action-size mismatch", r"actions have 2 dims but the env takes actions of shape \(7,\)"),
        ("empty dataset", "episode"),
        ("truncated dataset", "truncated"),
        ("unwritable output", "out"),
    ],
)
def test_failures_exit_2_with_a_one_line_named_error_and_write_nothing(recording, lam_dir, tmp_path, capsys, case, problem):
    import re

    out = tmp_path / "decoder"
    lam, data, extra = lam_dir, recording, []
    if case == "missing LAM":
        lam = "nowhere"
    elif case == "corrupt LAM":
        lam = _corrupt_lam(lam_dir, tmp_path)
    elif case == "unknown env":
        extra = ["--env", "latent_gym/Nope-v0"]
    elif case == "action-size mismatch":
        extra = ["--env", "latent_gym/FrankaLiftCube-v0"]
    elif case == "empty dataset":
        data = _empty_recording(recording, tmp_path)
    elif case == "truncated dataset":
        data = _truncated_recording(recording, tmp_path)
    elif case == "unwritable output":
        blocker = tmp_path / "a_file"
        blocker.write_text("")
        out = blocker / "decoder"  # its parent is a file
    assert main(_fit(lam, data, out, *extra)) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("latent-gym fit-decoder: error: ")
    assert re.search(problem, error[0], re.IGNORECASE), error[0]
    assert not out.exists()
