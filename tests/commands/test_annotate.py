"""`latent-gym annotate` end to end on tiny fake-env recordings and a tiny untrained LAM."""

import numpy as np
import pytest

from fakes import record_fake_episodes, tiny_config
from latent_gym.cli import main
from latent_gym.data import load_annotated_episodes


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """(action-free, labelled) recordings of three fake-env episodes each at 16x16."""
    root = tmp_path_factory.mktemp("data")
    return (
        record_fake_episodes(root / "videos", range(3), strip_actions=True, image_size=16),
        record_fake_episodes(root / "demos", range(3), image_size=16),
    )


@pytest.fixture(scope="module")
def lam_dir(tmp_path_factory):
    from latent_gym.lam import build, save

    return save(build(tiny_config()), tmp_path_factory.mktemp("lam") / "lam")


def _annotate(lam_dir, data, out, *extra):
    return ["annotate", "--lam", str(lam_dir), "--data", str(data), "--out", str(out), "--no-progress", *extra]


def test_labels_then_resumes(recordings, lam_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_annotate(lam_dir, recordings[0], out, "--batch-size", "2")) == 0
    assert capsys.readouterr().out.strip() == f"labelled 3 episode(s), 0 already labelled; latents in {out}"
    episodes = load_annotated_episodes(out)
    assert len(episodes) == 3 and all(np.isfinite(e.latents).all() and e.latents.shape[1] == 4 for e in episodes)
    assert main(_annotate(lam_dir, recordings[0], out, "--resume")) == 0
    assert "labelled 0 episode(s), 3 already labelled" in capsys.readouterr().out


@pytest.mark.parametrize(
    "case, problem",
    [
        ("labelled data", "--data {demos} holds action-labelled episodes; the action-free set must not carry actions: "
         "collect it with --strip-actions"),
        ("missing LAM", "--lam '{tmp}/nowhere' does not exist"),
        ("existing output", "--out {tmp}/taken exists and is not empty; pass --resume to continue an annotation or choose a new folder"),
        ("bad batch size", "batch_size must be an int >= 1, got 0"),
    ],
)  # fmt: skip
def test_failures_exit_2_with_one_line(recordings, lam_dir, tmp_path, capsys, case, problem):
    videos, demos = recordings
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    args = {
        "labelled data": _annotate(lam_dir, demos, tmp_path / "out"),
        "missing LAM": _annotate(tmp_path / "nowhere", videos, tmp_path / "out"),
        "existing output": _annotate(lam_dir, videos, tmp_path / "taken"),
        "bad batch size": _annotate(lam_dir, videos, tmp_path / "out", "--batch-size", "0"),
    }[case]
    assert main(args) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error == [f"latent-gym annotate: error: {problem.format(demos=demos, tmp=tmp_path)}"]
    assert not (tmp_path / "out").exists()
