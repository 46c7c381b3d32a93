"""`latent-gym import` and `latent-gym export` from the command line, and every command that reads
recordings run on imports (tiny LAMs and policies, the fixtures under tests/fixtures)."""

import json

import pytest

from fakes.interchange import LEROBOT_FIXTURES, LIBERO_FIXTURE, ROBOMIMIC_FIXTURE
from latent_gym.cli import main
from latent_gym.data import has_actions, load_annotated_episodes, load_episodes

SOURCES = {
    "lerobot v3.0": (LEROBOT_FIXTURES["v3.0 video"], "lerobot"),
    "lerobot v2.1": (LEROBOT_FIXTURES["v2.1 video"], "lerobot"),
    "robomimic": (ROBOMIMIC_FIXTURE, "robomimic"),
}
TINY_LAM = ["--paradigm", "lapo", "--regularizer", "ae", "--latent-dim", "4", "--lam.width", "8", "--lam.depth", "2",
            "--batch-size", "8", "--val-fraction", "0.34", "--val-samples", "8", "--steps", "2", "--num-threads", "1",
            "--no-progress"]  # fmt: skip
TINY_POLICY = [
    "--policy.image-size", "16", "--policy.width", "4", "--policy.feature-dim", "16", "--policy.head-hidden", "16",
    "--policy.chunk-size", "2", "--stage.steps", "2", "--stage.batch-size", "4", "--stage.no-show-progress",
    "--pretrain.steps", "2", "--pretrain.batch-size", "4", "--pretrain.no-show-progress",
]  # fmt: skip


def _import(src, out, source_format, *extra):
    return ["import", str(src), "--out", str(out), "--from", source_format, "--no-progress", *extra]


@pytest.mark.parametrize(
    "src, source_format, line",
    [
        (LEROBOT_FIXTURES["v3.0 video"], "lerobot", "2-d actions) of lerobot v3.0 {src}, camera observation.images.front (av1, lossy)"),
        (LEROBOT_FIXTURES["v3.0 images"], "lerobot", "2-d actions) of lerobot v3.0 {src}, camera observation.images.front (png, lossless)"),
        (LEROBOT_FIXTURES["v2.1 video"], "lerobot", "2-d actions) of lerobot v2.1 {src}, camera observation.images.front (av1, lossy)"),
        (LEROBOT_FIXTURES["v2.1 images"], "lerobot", "2-d actions) of lerobot v2.1 {src}, camera observation.images.front (png, lossless)"),
        (ROBOMIMIC_FIXTURE, "robomimic", "2-d actions) of robomimic robomimic {src}, camera agentview_image (raw, lossless)"),
        (LIBERO_FIXTURE, "robomimic", "2-d actions) of robomimic libero {src}, camera agentview_rgb (raw, lossless)"),
    ],
)  # fmt: skip
def test_every_fixture_imports_from_the_command_line(tmp_path, capsys, src, source_format, line):
    out = tmp_path / "rec"
    assert main(_import(src, out, source_format)) == 0
    assert capsys.readouterr().out.strip() == f"imported 3 episode(s), 25 frames ({line.format(src=src)}, into {out}"
    assert len(load_episodes(out)) == 3


@pytest.mark.parametrize("name", list(SOURCES))
def test_train_lam_score_and_annotate_read_an_import_like_a_collection(tmp_path, capsys, name):
    src, source_format = SOURCES[name]
    demos, videos, lam = tmp_path / "demos", tmp_path / "videos", tmp_path / "lam"
    assert main(_import(src, demos, source_format, "--image-size", "16")) == 0
    assert main(_import(src, videos, source_format, "--image-size", "16", "--no-actions")) == 0
    assert has_actions(demos) and not has_actions(videos)
    assert main(["train-lam", "--data", str(demos), "--out", str(lam), *TINY_LAM]) == 0
    assert "trained to step 2 (completed)" in capsys.readouterr().out
    assert main(["score", "--lam", str(lam), "--data", str(demos), "--val-fraction", "0.34", "--no-progress"]) == 0
    table = capsys.readouterr().out.strip().splitlines()
    assert table[0].startswith("| Checkpoint | Linear probe") and table[2].startswith(f"| {lam} | ")
    assert main(["annotate", "--lam", str(lam), "--data", str(videos), "--out", str(tmp_path / "ann"), "--no-progress"]) == 0
    episodes = load_annotated_episodes(tmp_path / "ann")
    assert [len(e.latents) for e in episodes] == [7, 9, 6] and all(e.latents.shape[1] == 4 for e in episodes)


def test_an_action_free_import_is_stage_ii_video_and_its_annotation_exports(tmp_path, capsys):
    src = LEROBOT_FIXTURES["v3.0 video"]
    demos, videos, lam, annotation = tmp_path / "demos", tmp_path / "videos", tmp_path / "lam", tmp_path / "ann"
    assert main(_import(src, demos, "lerobot", "--image-size", "16")) == 0
    assert main(_import(src, videos, "lerobot", "--image-size", "16", "--no-actions")) == 0
    assert main(["train-lam", "--data", str(demos), "--out", str(lam), *TINY_LAM]) == 0
    argv = ["fit-decoder", "--lam", str(lam), "--data", str(demos), "--out", str(tmp_path / "decoder"), "--steps", "3"]
    assert main([*argv, "--batch-size", "4", "--val-fraction", "0.34", "--num-threads", "1", "--no-progress"]) == 0
    assert main(["annotate", "--lam", str(lam), "--data", str(videos), "--out", str(annotation), "--no-progress"]) == 0
    capsys.readouterr()
    policy = ["train-policy", "--strategy", "lap", "--demos", str(demos), "--videos", str(annotation), "--lam", str(lam)]
    assert main([*policy, "--out", str(tmp_path / "policy"), *TINY_POLICY]) == 0
    printed = capsys.readouterr().out
    assert "lap pretraining: 2 steps done" in printed and "lap final stage: 2 steps done" in printed
    out = tmp_path / "lerobot"
    assert main(["export", str(annotation), "--to", "lerobot", "--out", str(out), "--frames", "av1", "--no-progress"]) == 0
    assert capsys.readouterr().out.strip() == (
        f"exported 3 episode(s), 25 frames of the annotation as LeRobotDataset v3.0 (av1 frames, lossy; 10 fps) into {out}; "
        "features: observation.images.front, observation.state, latent_action, timestamp, frame_index, episode_index, index, task_index"
    )
    assert json.loads((out / "meta/info.json").read_text())["features"]["latent_action"]["shape"] == [4]


def test_export_then_import_from_the_command_line(tmp_path, capsys):
    assert main(_import(LEROBOT_FIXTURES["v2.1 images"], tmp_path / "rec", "lerobot")) == 0
    assert main(["export", str(tmp_path / "rec"), "--out", str(tmp_path / "lerobot"), "--no-progress"]) == 0
    assert main(_import(tmp_path / "lerobot", tmp_path / "back", "lerobot")) == 0
    assert "(png, lossless)" in capsys.readouterr().out.splitlines()[-1]
    for a, b in zip(load_episodes(tmp_path / "back"), load_episodes(tmp_path / "rec"), strict=True):
        assert (
            (a["pixels"] == b["pixels"]).all() and (a["actions"] == b["actions"]).all() and a["instruction"] == b["instruction"]
        )


@pytest.mark.parametrize(
    "argv, problem",
    [
        (["import", "{tmp}/nowhere", "--out", "{tmp}/out", "--from", "lerobot"], "no LeRobot dataset at {tmp}/nowhere: the path does not exist"),
        (["import", str(ROBOMIMIC_FIXTURE), "--out", "{tmp}/out", "--from", "hub"], "--from must be one of ['lerobot', 'robomimic'], got 'hub'"),
        (["import", str(LIBERO_FIXTURE), "--out", "{tmp}/out", "--from", "lerobot"],
         f"{LIBERO_FIXTURE} is a file; a LeRobotDataset is a folder holding meta/info.json (for an HDF5 file use --from robomimic)"),
        (["import", str(LEROBOT_FIXTURES["v3.0 video"]), "--out", "{tmp}/out", "--from", "robomimic"],
         f"{LEROBOT_FIXTURES['v3.0 video']} is a folder; a robomimic or LIBERO dataset is one .hdf5 file (a LeRobotDataset? use --from lerobot)"),
        (["import", str(ROBOMIMIC_FIXTURE), "--out", "{tmp}/taken", "--from", "robomimic"], "--out {tmp}/taken already exists and is not empty; choose a new folder"),
        (["export", "{tmp}/taken", "--out", "{tmp}/out"], "no dataset at {tmp}/taken: expected a latent_gym recording (an 'episodes/' folder of finished episodes) or a Minari dataset folder holding metadata.json"),
        (["export", "{tmp}/nowhere", "--out", "{tmp}/out", "--to", "rlds"], "to must be one of ['lerobot'], got 'rlds'"),
    ],
)  # fmt: skip
def test_bad_input_is_one_error_line_exit_2_and_nothing_written(tmp_path, capsys, argv, problem):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    argv = [part.format(tmp=tmp_path) for part in argv]
    assert main([*argv, "--no-progress"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"latent-gym {argv[0]}: error: {problem.format(tmp=tmp_path)}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_a_missing_flag_is_tyros_error_and_exit_2(tmp_path, capsys):
    assert main(["import", str(ROBOMIMIC_FIXTURE), "--out", str(tmp_path / "out")]) == 2
    assert "--from" in capsys.readouterr().err and not (tmp_path / "out").exists()
