"""Every error that suggests a command: provoke it, run the command it suggests, and check that the
command works and that what it was meant to fix is fixed (tiny fake-env recordings and an untrained LAM)."""

import re
import shlex
import shutil

import numpy as np
import pytest

from fakes import record_fake_episodes, tiny_config
from latent_gym.cli import main

FAKE_ENV = "fakes.envs:FakePixels-v0"
TINY_POLICY = [
    "--policy.image-size", "16", "--policy.width", "4", "--policy.feature-dim", "16", "--policy.head-hidden", "16",
    "--policy.chunk-size", "2", "--stage.steps", "2", "--stage.batch-size", "4", "--stage.no-show-progress",
    "--pretrain.steps", "2", "--pretrain.batch-size", "4", "--pretrain.no-show-progress",
]  # fmt: skip
TINY_LAM = ["--paradigm", "lapo", "--regularizer", "ae", "--latent-dim", "4", "--lam.width", "8", "--lam.depth", "2",
            "--batch-size", "8", "--val-fraction", "0.3", "--val-samples", "8", "--steps", "2", "--num-threads", "1",
            "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Action-free and labelled recordings (3 episodes each, 16x16), two LAMs and an annotation by the first."""
    import torch

    from latent_gym.lam import build, save

    root = tmp_path_factory.mktemp("advice")
    videos = record_fake_episodes(root / "videos", range(3), strip_actions=True, image_size=16)
    demos = record_fake_episodes(root / "demos", range(3, 6), image_size=16)
    torch.manual_seed(0)
    lam = save(build(tiny_config()), root / "lam")
    torch.manual_seed(1)
    other = save(build(tiny_config()), root / "other-lam")
    annotation = root / "annotation"
    assert main(["annotate", "--data", str(videos), "--lam", str(lam), "--out", str(annotation), "--no-progress"]) == 0
    return {"videos": videos, "demos": demos, "lam": lam, "other": other, "annotation": annotation}


def error_of(argv, capsys) -> str:
    """``argv``'s one-line error (it must exit 2 with one)."""
    capsys.readouterr()
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"latent-gym {argv[0]}: error: "), lines
    return lines[0]


def suggested(message: str, **placeholders) -> list[list[str]]:
    """The `latent-gym ...` commands quoted in ``message``, as argv for ``main``, placeholders filled in."""
    commands = re.findall(r"`latent-gym ([^`]+)`", message)
    assert commands, f"no command suggested in {message!r}"
    return [[str(placeholders.get(word, word)) for word in shlex.split(command)] for command in commands]


def run_ok(argv, capsys) -> None:
    capsys.readouterr()
    code = main([*argv])
    assert code == 0, capsys.readouterr().err


def train_policy(out, demos, *extra) -> list[str]:
    return ["train-policy", "--demos", str(demos), "--out", str(out), *TINY_POLICY, *extra]


@pytest.mark.parametrize("videos", ["recording", "missing"])
def test_videos_that_are_no_annotation_suggest_annotating_them(data, tmp_path, capsys, videos):
    path = data["videos"] if videos == "recording" else tmp_path / "nowhere"
    argv = train_policy(tmp_path / "policy", data["demos"], "--strategy", "lap", "--lam", str(data["lam"]), "--videos", str(path))
    message = error_of(argv, capsys)
    assert "no annotation at" in message
    (command,) = suggested(message, NEW_FOLDER=tmp_path / "new", RECORDING=data["videos"])
    assert command[:1] == ["annotate"] and str(data["lam"]) in command  # the LAM the command was given
    run_ok(command, capsys)
    annotated = command[command.index("--out") + 1]
    run_ok(
        train_policy(tmp_path / "policy", data["demos"], "--strategy", "lap", "--lam", str(data["lam"]), "--videos", annotated),
        capsys,
    )


@pytest.mark.parametrize("damage", ["missing", "unreadable", "wrong shape"])
def test_damaged_latents_suggest_resuming_the_annotation(data, tmp_path, capsys, damage):
    annotation = tmp_path / "annotation"
    shutil.copytree(data["annotation"], annotation)
    latents = sorted((annotation / "latents").iterdir())[0]
    if damage == "missing":
        latents.unlink()
    elif damage == "unreadable":
        latents.write_bytes(b"not npy")
    else:
        np.save(latents, np.zeros((1, 4), np.float32))
    argv = train_policy(
        tmp_path / "policy", data["demos"], "--strategy", "lap", "--lam", str(data["lam"]), "--videos", str(annotation)
    )
    message = error_of(argv, capsys)
    if damage != "missing":
        assert "delete" in message
        latents.unlink()  # what the message says to do first
    (command,) = suggested(message)
    assert command[-1] == "--resume"
    run_ok(command, capsys)
    assert "labelled 1 episode(s), 2 already labelled" in capsys.readouterr().out
    run_ok(argv, capsys)


def test_videos_of_another_lam_suggest_annotating_them_again(data, tmp_path, capsys):
    argv = ["--strategy", "lap", "--lam", str(data["other"])]
    message = error_of(train_policy(tmp_path / "policy", data["demos"], *argv, "--videos", str(data["annotation"])), capsys)
    assert "was annotated by another LAM" in message
    (command,) = suggested(message, NEW_FOLDER=tmp_path / "new")
    run_ok(command, capsys)
    run_ok(train_policy(tmp_path / "policy", data["demos"], *argv, "--videos", str(tmp_path / "new")), capsys)


def test_states_missing_for_proprio_suggest_recording_them(data, tmp_path, capsys):
    message = error_of(train_policy(tmp_path / "policy", data["demos"], "--strategy", "scratch", "--proprio"), capsys)
    (collect,) = suggested(message, ENV_ID=FAKE_ENV, N=3, NEW_FOLDER=tmp_path / "demos")
    run_ok([*collect, "--image-size", "16", "--no-progress"], capsys)
    run_ok(train_policy(tmp_path / "policy", tmp_path / "demos", "--strategy", "scratch", "--proprio"), capsys)
    # Videos without states: record them again action-free, then label them.
    lap = ["--strategy", "lap", "--proprio", "--lam", str(data["lam"])]
    message = error_of(train_policy(tmp_path / "lap", tmp_path / "demos", *lap, "--videos", str(data["annotation"])), capsys)
    placeholders = dict(ENV_ID=FAKE_ENV, N=3, NEW_FOLDER=tmp_path / "videos", LAM=data["lam"], NEW_ANNOTATION=tmp_path / "ann")
    collect, annotate = suggested(message, **placeholders)
    run_ok([*collect, "--image-size", "16", "--no-progress"], capsys)
    run_ok(annotate, capsys)
    run_ok(train_policy(tmp_path / "lap", tmp_path / "demos", *lap, "--videos", str(tmp_path / "ann")), capsys)


def test_a_missing_dataset_suggests_collecting_one(tmp_path, capsys):
    argv = ["train-lam", "--data", str(tmp_path / "rec"), "--out", str(tmp_path / "lam"), *TINY_LAM]
    message = error_of(argv, capsys)
    (command,) = suggested(message, ENV_ID=FAKE_ENV, N=6)
    run_ok([*command, "--image-size", "16", "--no-progress"], capsys)
    run_ok(argv, capsys)


def test_an_existing_output_suggests_resume(data, tmp_path, capsys):
    runs = {
        "collect": ["collect", "--env", FAKE_ENV, "--episodes", "2", "--image-size", "16", "--out", str(tmp_path / "rec"), "--no-progress"],
        "annotate": ["annotate", "--data", str(data["videos"]), "--lam", str(data["lam"]), "--out", str(tmp_path / "ann"), "--no-progress"],
        "train-lam": ["train-lam", "--data", str(data["demos"]), "--out", str(tmp_path / "lam"), *TINY_LAM],
    }  # fmt: skip
    for argv in runs.values():
        run_ok(argv, capsys)
        message = error_of(argv, capsys)  # the same command again
        assert re.search(r"pass (resume=True \()?--resume\b", message), message
        run_ok([*argv, "--resume"], capsys)


@pytest.mark.filterwarnings("ignore:RecordFramePairs")  # BlackoutPatch-v0's frames turn black on purpose
def test_an_expert_missing_suggests_the_random_policy(tmp_path, capsys):
    argv = ["collect", "--env", "fakes.envs:BlackoutPatch-v0", "--episodes", "1", "--out", str(tmp_path / "rec"), "--no-progress"]
    message = error_of(argv, capsys)
    flag, value = re.search(r"use (--policy) (\w+)", message).groups()
    run_ok([*argv, flag, value], capsys)


def test_a_strategy_without_latents_or_pretraining_names_the_flags_to_change(data, tmp_path, capsys):
    message = error_of(train_policy(tmp_path / "p", data["demos"], "--strategy", "lap"), capsys)
    assert "pass --videos (an annotated action-free set) and --lam" in message
    run_ok(
        train_policy(
            tmp_path / "p", data["demos"], "--strategy", "lap", "--videos", str(data["annotation"]), "--lam", str(data["lam"])
        ),
        capsys,
    )
    message = error_of(
        train_policy(tmp_path / "q", data["demos"], "--strategy", "scratch", "--pretrained", str(tmp_path / "p")), capsys
    )
    assert "drop --pretrained" in message
    run_ok(train_policy(tmp_path / "q", data["demos"], "--strategy", "scratch"), capsys)


def test_a_folder_that_is_no_study_suggests_running_one(tmp_path, capsys, monkeypatch):
    from fakes.study import MICRO
    from latent_gym.study import stages

    def fails_fast(context):
        raise RuntimeError("not run in this test")

    for kind in list(stages.STAGE_FUNCTIONS):
        monkeypatch.setitem(stages.STAGE_FUNCTIONS, kind, fails_fast)
    spec = tmp_path / "micro.toml"
    spec.write_text(MICRO)
    message = error_of(["study", "status", str(tmp_path / "study")], capsys)
    (command,) = suggested(message, SPEC=spec)
    capsys.readouterr()
    assert main(command) == 1  # its stages fail here, but the folder is a study now
    run_ok(["study", "status", str(tmp_path / "study")], capsys)


def test_a_decoder_in_the_old_layout_suggests_refitting_it(data, tmp_path, capsys):
    from latent_gym.decoders import load_decoder

    stem = tmp_path / "decoder"
    for suffix in (".safetensors", ".json"):
        stem.with_name(stem.name + suffix).write_text("{}")
    with pytest.raises(FileNotFoundError, match="old two-file layout") as caught:
        load_decoder(stem)
    (command,) = suggested(str(caught.value), LAM_DIR=data["lam"], DATA_DIR=data["demos"])
    run_ok([*command, "--steps", "2", "--no-progress"], capsys)
    assert load_decoder(stem).latent_dim == 4


def test_the_stand_in_warnings_name_flags_that_train_lam_takes(capsys):
    from latent_gym.lam.deltas.stand_ins import _HOW_TO_GET_THE_REAL_ONE

    flags = {flag for advice in _HOW_TO_GET_THE_REAL_ONE.values() for flag in re.findall(r"--[a-z0-9.-]+", advice)}
    assert flags == {"--lam.dinov2-weights", "--lam.flow-backend", "--lam.raft-weights"}
    run_ok(["train-lam", "--help"], capsys)
    listed = capsys.readouterr().out
    assert all(f"{flag} " in listed for flag in flags)
