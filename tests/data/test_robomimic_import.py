"""Importing robomimic and LIBERO HDF5 files (tests/fixtures, written with h5py) as recordings."""

import json

import h5py
import numpy as np
import pytest

from fakes.interchange import LIBERO_FIXTURE, ROBOMIMIC_FIXTURE, TASKS, fixture_episodes
from latent_gym.data import has_actions, load_episodes
from latent_gym.data.importing import IMPORT_FILE, ImportConfig, import_dataset
from latent_gym.frames import resize_frames


def _import(src, out, **settings):
    return import_dataset(ImportConfig(src=str(src), out=str(out), source_format="robomimic", show_progress=False, **settings))


def test_robomimic_demos_with_next_obs_keep_every_action(tmp_path):
    result = _import(ROBOMIMIC_FIXTURE, tmp_path / "rec")
    assert result.dataset.version == "robomimic" and result.dataset.camera == "agentview_image" and result.dataset.fps == 10
    assert not result.dataset.lossy_frames and result.frames == 25
    for got, expected in zip(load_episodes(tmp_path / "rec"), fixture_episodes(), strict=True):
        # obs then the last next_obs: every frame; the file holds the N - 1 actions between them
        np.testing.assert_array_equal(got["pixels"], expected["frames"]["front"])
        np.testing.assert_array_equal(got["actions"], expected["action"][:-1])
        np.testing.assert_array_equal(got["rewards"], expected["reward"][:-1])
        assert got["instruction"] == "" and got["task_id"] == "Square"


def test_libero_frames_are_turned_upright_and_the_instruction_read(tmp_path):
    result = _import(LIBERO_FIXTURE, tmp_path / "rec")
    assert result.dataset.version == "libero" and result.dataset.camera == "agentview_rgb"
    for got, expected in zip(load_episodes(tmp_path / "rec"), fixture_episodes(), strict=True):
        np.testing.assert_array_equal(got["pixels"], expected["frames"]["front"])  # stored bottom row first
        # as many actions as frames: the last one's outcome is not in the file
        np.testing.assert_array_equal(got["actions"], expected["action"][:-1])
        assert got["instruction"] == TASKS[0] and got["task_id"] == "libero_tabletop_manipulation"


@pytest.mark.parametrize(
    "src, camera, key",
    [(ROBOMIMIC_FIXTURE, "eye_in_hand", "robot0_eye_in_hand_image"), (LIBERO_FIXTURE, "eye_in_hand", "eye_in_hand_rgb")],
)
def test_camera_names_of_either_project(tmp_path, src, camera, key):
    result = _import(src, tmp_path / "rec", camera=camera, image_size=16, episodes=(2,), no_actions=True)
    assert result.dataset.camera == key
    (episode,) = load_episodes(tmp_path / "rec")
    np.testing.assert_array_equal(episode["pixels"], resize_frames(fixture_episodes()[2]["frames"]["wrist"], 16))
    assert not has_actions(tmp_path / "rec")
    assert json.loads((tmp_path / "rec" / IMPORT_FILE).read_text())["source"]["frame_encoding"] == "raw"


def _write(path, frames, **attrs):
    with h5py.File(path, "w") as file:
        data = file.create_group("data")
        for key, value in attrs.items():
            data.attrs[key] = value
        if frames is not None:
            demo = data.create_group("demo_0")
            demo.create_group("obs").create_dataset("agentview_image", data=frames)
            demo.create_dataset("actions", data=np.zeros((len(frames), 7)))


def test_non_square_frames_need_an_image_size(tmp_path):
    _write(tmp_path / "wide.hdf5", np.zeros((4, 32, 48, 3), np.uint8))
    with pytest.raises(ValueError, match="has 48x32 frames; latent_gym's frames are square: pass --image-size N"):
        _import(tmp_path / "wide.hdf5", tmp_path / "rec")
    assert not (tmp_path / "rec").exists()
    _import(tmp_path / "wide.hdf5", tmp_path / "rec", image_size=16)
    (episode,) = load_episodes(tmp_path / "rec")
    assert episode["pixels"].shape == (4, 16, 16, 3) and episode["actions"].shape == (3, 7)


@pytest.mark.parametrize(
    "case, problem",
    [
        ("not hdf5", "cannot open {src} as an HDF5 file"),
        ("no demos", "{src} holds no demos (no data/demo_<k> groups)"),
        ("bad json", "{src}: data.attrs['problem_info'] is not valid JSON"),
        ("a folder", "{src} is a folder; a robomimic or LIBERO dataset is one .hdf5 file"),
        ("missing", "no robomimic HDF5 file at {src}: the path does not exist"),
    ],
)
def test_bad_files_are_refused_before_anything_is_written(tmp_path, case, problem):
    src = tmp_path / "src.hdf5"
    if case == "not hdf5":
        src.write_text("not an HDF5 file")
    elif case == "no demos":
        _write(src, None)
    elif case == "bad json":
        _write(src, np.zeros((3, 8, 8, 3), np.uint8), problem_info="{")
    elif case == "a folder":
        src.mkdir()
    with pytest.raises((ValueError, OSError)) as error:
        _import(src, tmp_path / "rec")
    assert problem.format(src=src) in str(error.value)
    assert not (tmp_path / "rec").exists()
