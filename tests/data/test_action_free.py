"""Action-free recordings (``collect --strip-actions``) and the checks that keep them apart from labelled ones."""

import json
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from fakes import record_fake_episodes, tiny_config
from latent_gym.cli import main
from latent_gym.data import (
    CollectConfig,
    FramePairDataset,
    collect,
    has_actions,
    load_episodes,
    merge_recordings,
    require_action_free,
    require_labelled,
)
from latent_gym.data.minari_io import EPISODE_FILE, HDF5_FILE, read_episode_record, recorded_episode_dirs

FRANKA = "latent_gym/FrankaLiftCube-v0"


def _collect(out, strip_actions):
    values = dict(env_id=FRANKA, episodes=2, image_size=16, max_steps=3, show_progress=False)
    collect(CollectConfig(out=str(out), strip_actions=strip_actions, **values))
    return out


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """The same two Franka expert episodes (seeds 0, 1; 3 steps at 16x16), action-free and labelled."""
    root = tmp_path_factory.mktemp("franka")
    return _collect(root / "videos", True), _collect(root / "demos", False)


@pytest.fixture(scope="module")
def lam_dir(tmp_path_factory):
    from latent_gym.lam import build, save

    return save(build(tiny_config()), tmp_path_factory.mktemp("lam") / "lam")


def test_stripped_episodes_keep_everything_but_the_actions(recordings):
    videos, demos = map(load_episodes, recordings)
    assert [e["seed"] for e in videos] == [0, 1]
    for video, demo in zip(videos, demos):
        assert "actions" not in video and demo["actions"].shape == (3, 7)
        for key in ("pixels", "rewards", "is_success", "terminations", "truncations"):
            np.testing.assert_array_equal(video[key], demo[key])
    records = [[read_episode_record(e)["instruction"] for e in recorded_episode_dirs(r)] for r in recordings]
    assert records[0] == records[1] and all(records[0])


def test_the_sidecar_says_so_and_the_stored_actions_are_nan(recordings):
    videos, demos = recordings
    for episode in recorded_episode_dirs(videos):
        assert json.loads((episode / EPISODE_FILE).read_text())["has_actions"] is False
        with h5py.File(episode / HDF5_FILE) as file:
            stored = file["episode_0"]["actions"][()]
        assert stored.shape == (3, 7) and np.isnan(stored).all()
    assert all(json.loads((e / EPISODE_FILE).read_text())["has_actions"] for e in recorded_episode_dirs(demos))
    assert json.loads((videos / "collection.json").read_text())["strip_actions"] is True
    assert (has_actions(videos), has_actions(demos)) == (False, True)


def test_recordings_older_than_the_flag_have_actions(recordings, tmp_path):
    old = shutil.copytree(recordings[1], tmp_path / "old")
    for episode in recorded_episode_dirs(old):
        record = json.loads((episode / EPISODE_FILE).read_text())
        del record["has_actions"]
        (episode / EPISODE_FILE).write_text(json.dumps(record))
    assert has_actions(old) and load_episodes(old)[0]["actions"].shape == (3, 7)


def test_require_names_the_flag_and_the_fix(recordings):
    videos, demos = recordings
    require_action_free(videos)
    require_labelled(demos)
    with pytest.raises(
        ValueError, match=f"^--videos {demos} holds action-labelled episodes; .* collect it with --strip-actions$"
    ):
        require_action_free(demos)
    with pytest.raises(
        ValueError, match=rf"^--demos {videos} is action-free \(collected with --strip-actions\): the labelled set needs actions$"
    ):
        require_labelled(videos)
    with pytest.raises(ValueError, match="^--data "):
        require_labelled(videos, "--data")


def test_a_recording_of_both_kinds_is_refused_by_name(recordings, tmp_path):
    mixed = tmp_path / "mixed"
    shutil.copytree(recordings[1], mixed)
    shutil.copytree(recorded_episode_dirs(recordings[0])[0], mixed / "episodes" / "seed_000000000007")
    with pytest.raises(ValueError, match=f"{mixed} mixes action-labelled and action-free episodes"):
        has_actions(mixed)


def test_merge_refuses_to_mix_the_kinds(recordings, tmp_path):
    videos, demos = recordings
    with pytest.raises(ValueError, match=f"action-free shards: {demos} has actions, {videos} was collected with --strip-actions"):
        merge_recordings([videos, demos], tmp_path / "merged", show_progress=False)
    # Without collection.json (RecordFramePairs recordings) the episodes say it.
    free, labelled = tmp_path / "free", tmp_path / "labelled"
    record_fake_episodes(free, [0], strip_actions=True)
    record_fake_episodes(labelled, [1])
    assert main(["merge", str(labelled), str(free), "--out", str(tmp_path / "m2"), "--no-progress"]) == 2
    assert not (tmp_path / "m2").exists() and not (tmp_path / "merged").exists()
    assert merge_recordings([videos, videos], tmp_path / "same", show_progress=False) == 2
    assert not has_actions(tmp_path / "same")


def test_resuming_refuses_the_other_kind_but_old_settings_count_as_labelled(recordings, tmp_path):
    with pytest.raises(ValueError, match=r"strip_actions: True vs False"):
        collect(CollectConfig(env_id=FRANKA, out=str(recordings[0]), episodes=2, image_size=16, max_steps=3, resume=True))
    old = shutil.copytree(recordings[1], tmp_path / "old")
    settings = json.loads((old / "collection.json").read_text())
    del settings["strip_actions"]
    (old / "collection.json").write_text(json.dumps(settings))
    result = collect(CollectConfig(env_id=FRANKA, out=str(old), episodes=2, image_size=16, max_steps=3, resume=True))
    assert (result.recorded, result.skipped) == (0, 2)


def test_frame_pairs_of_an_action_free_recording_have_no_actions(recordings):
    dataset = FramePairDataset(recordings[0], offsets=(1, 2), split="all")
    assert not dataset.has_actions and len(dataset) == 2 * (3 + 2)
    item = dataset[0]
    assert set(item) == {"obs", "next_obs", "offset"}
    transitions = dataset.transitions()
    assert transitions.actions is None and transitions.obs.shape == (6, 16, 16, 3)


def test_train_lam_runs_on_action_free_data(recordings, tmp_path):
    # A child process: torch's first optimizer imports triton, which crashes once MuJoCo's EGL
    # context is loaded in the same process (the recordings fixture renders in this one).
    out = tmp_path / "lam"
    tiny = ["--latent-dim", "4", "--lam.width", "8", "--lam.depth", "2", "--batch-size", "2", "--val-samples", "2"]
    args = ["train-lam", "--data", str(recordings[0]), "--out", str(out), "--steps", "2", "--val-fraction", "0.5", *tiny]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    finished = subprocess.run(
        [sys.executable, "-m", "latent_gym.cli", *args, "--no-progress"], capture_output=True, text=True, timeout=180, env=env
    )
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert "trained to step 2 (completed)" in finished.stdout and (out / "model.safetensors").is_file()


@pytest.mark.parametrize(
    "command, reason",
    [
        (["fit-decoder", "--out", "{tmp}/decoder", "--steps", "2"], "a decoder learns the recorded actions"),
        (["score"], "the probes regress the recorded actions"),
    ],
)
def test_commands_that_need_actions_exit_2_naming_the_action_free_data(recordings, lam_dir, tmp_path, capsys, command, reason):
    name, *rest = command
    args = [name, "--lam", str(lam_dir), "--data", str(recordings[0]), "--no-progress", *(a.format(tmp=tmp_path) for a in rest)]
    assert main(args) == 2
    error = capsys.readouterr().err.strip()
    assert (
        error
        == f"latent-gym {name}: error: --data {recordings[0]} is action-free (collected with --strip-actions): {reason} from the latents"
    )
    assert not (tmp_path / "decoder").exists()


def test_probes_and_decoders_name_missing_actions():
    from latent_gym.decoders.fitting import encode_episode_pairs
    from latent_gym.metrics.probes import fit_probe

    with pytest.raises(ValueError, match="a_train is missing: probes regress physical actions"):
        fit_probe(np.zeros((4, 2)), None, np.zeros((4, 2)), np.zeros((4, 1)))
    with pytest.raises(ValueError, match="episode 0 has no actions"):
        encode_episode_pairs(None, [{"pixels": np.zeros((3, 16, 16, 3), np.uint8)}])
