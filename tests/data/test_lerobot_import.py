"""Importing LeRobotDataset folders (v2.1 and v3.0, written by LeRobot itself: tests/fixtures) as recordings."""

import json
import shutil

import numpy as np
import pytest

from fakes.interchange import LEROBOT_FIXTURES, TASKS, assert_close_frames, fixture_episodes
from latent_gym.data import has_actions, load_episodes
from latent_gym.data.importing import IMPORT_FILE, ImportConfig, import_dataset
from latent_gym.data.minari_io import read_episode_record, recorded_episode_dirs
from latent_gym.frames import resize_frames


def _import(src, out, **settings):
    return import_dataset(ImportConfig(src=str(src), out=str(out), source_format="lerobot", show_progress=False, **settings))


@pytest.mark.parametrize("name", list(LEROBOT_FIXTURES))
def test_every_fixture_imports_its_frames_actions_states_and_instructions(tmp_path, name):
    result = _import(LEROBOT_FIXTURES[name], tmp_path / "rec")
    video = name.endswith("video")
    assert (result.episodes, result.frames) == (3, 25)
    assert result.dataset.version == name.split()[0]
    assert (result.dataset.frame_encoding, result.dataset.lossy_frames) == (("av1", True) if video else ("png", False))
    episodes = load_episodes(tmp_path / "rec")
    for got, expected in zip(episodes, fixture_episodes(), strict=True):
        front = expected["frames"]["front"]
        if video:
            assert_close_frames(got["pixels"], front)
        else:
            np.testing.assert_array_equal(got["pixels"], front)  # PNG: bit for bit
        # N rows -> N frames and N - 1 steps: the last row's action has no frame after it.
        np.testing.assert_array_equal(got["actions"], expected["action"][:-1])
        np.testing.assert_array_equal(got["state"], expected["state"])
        np.testing.assert_array_equal(got["rewards"], expected["reward"][:-1])
        assert got["instruction"] == expected["task"] and got["camera"] == "front" and got["seed"] is None
        # The fixture succeeds on its last row's action: that counts for the last frame.
        assert got["is_success"].tolist() == [False] * (len(front) - 2) + [True]
    assert [episode["instruction"] for episode in episodes] == [TASKS[0], TASKS[1], TASKS[0]]


@pytest.mark.parametrize("name", ["v3.0 video", "v2.1 video"])
def test_video_frames_decode_as_lerobot_decodes_them(tmp_path, name):
    folder = LEROBOT_FIXTURES[name]
    _import(folder, tmp_path / "rec")
    # What LeRobotDataset(..., video_backend="pyav") returned for the same files (make_lerobot_fixtures.py).
    decoded_by_lerobot = np.load(folder.with_name(folder.name + "_decoded.npz"))["front"]
    np.testing.assert_array_equal(np.concatenate([e["pixels"] for e in load_episodes(tmp_path / "rec")]), decoded_by_lerobot)


def test_the_recording_says_where_it_came_from_and_whether_its_frames_are_lossy(tmp_path):
    _import(LEROBOT_FIXTURES["v3.0 video"], tmp_path / "rec", camera="wrist", episodes=(2, 0))
    document = json.loads((tmp_path / "rec" / IMPORT_FILE).read_text())
    source = document["source"]
    assert document["format"] == "latent_gym.import" and document["episodes"] == 2
    assert source["format"] == "lerobot" and source["version"] == "v3.0" and source["fps"] == 10
    assert source["camera"] == "observation.images.wrist" and source["lossy_frames"] is True and source["frame_encoding"] == "av1"
    assert source["cameras"] == ["observation.images.front", "observation.images.wrist"]
    assert document["settings"]["episodes"] == [2, 0] and document["settings"]["camera"] == "wrist"
    records = [read_episode_record(path) for path in recorded_episode_dirs(tmp_path / "rec")]
    assert [record["source"]["episode"] for record in records] == [0, 2]
    assert all(record["source"]["lossy_frames"] and record["env_id"] == "lerobot:lerobot_v30_video" for record in records)
    assert not (tmp_path / "rec.importing").exists()


def test_camera_image_size_and_a_subset_of_episodes(tmp_path):
    _import(LEROBOT_FIXTURES["v3.0 images"], tmp_path / "rec", camera="observation.images.wrist", image_size=16, episodes=(1,))
    (episode,) = load_episodes(tmp_path / "rec")
    expected = fixture_episodes()[1]
    np.testing.assert_array_equal(episode["pixels"], resize_frames(expected["frames"]["wrist"], 16))
    assert episode["instruction"] == expected["task"] and episode["camera"] == "wrist"


def test_no_actions_gives_an_action_free_recording(tmp_path):
    result = _import(LEROBOT_FIXTURES["v2.1 images"], tmp_path / "rec", no_actions=True)
    assert not has_actions(tmp_path / "rec") and result.no_actions
    episodes = load_episodes(tmp_path / "rec")
    assert all("actions" not in episode for episode in episodes)
    assert [episode["instruction"] for episode in episodes] == [e["task"] for e in fixture_episodes()]


def test_jpeg_frames_are_recorded_as_lossy(tmp_path):
    import cv2
    import pyarrow as pa
    import pyarrow.parquet as pq

    src = tmp_path / "jpeg"
    shutil.copytree(LEROBOT_FIXTURES["v3.0 images"], src)
    path = src / "data/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    column = "observation.images.front"
    cells = []
    for cell in table.column(column).to_pylist():
        image = cv2.imdecode(np.frombuffer(cell["bytes"], np.uint8), cv2.IMREAD_COLOR)
        cells.append({"bytes": cv2.imencode(".jpg", image)[1].tobytes(), "path": None})
    table = table.set_column(table.schema.get_field_index(column), column, pa.array(cells, table.schema.field(column).type))
    pq.write_table(table, path)
    result = _import(src, tmp_path / "rec")
    assert (result.dataset.frame_encoding, result.dataset.lossy_frames) == ("jpeg", True)
    assert_close_frames(load_episodes(tmp_path / "rec")[0]["pixels"], fixture_episodes()[0]["frames"]["front"], tolerance=8)


def _edit_info(folder, **changes):
    info_path = folder / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info.update(changes)
    info_path.write_text(json.dumps(info))


@pytest.mark.parametrize(
    "damage, problem",
    [
        ("no info", "no LeRobot dataset at {src}: {src}/meta/info.json not found"),
        ("corrupt info", "{src}/meta/info.json is not valid JSON"),
        ("old version", "{src}/meta/info.json has codebase_version 'v1.6'; latent_gym reads LeRobotDataset v2.0, v2.1, v3.0"),
        ("no camera", "{src} has no camera stream (no HxWx3 uint8 frames)"),
        ("missing episode", "--episodes 5: not in {src}, which has episodes 0-2"),
        ("not square", "has 48x32 frames; latent_gym's frames are square: pass --image-size N to resize them to NxN"),
    ],
)
def test_bad_datasets_are_refused_before_anything_is_written(tmp_path, damage, problem):
    src = tmp_path / "src"
    shutil.copytree(LEROBOT_FIXTURES["v3.0 video"], src)
    settings = {}
    if damage == "no info":
        (src / "meta" / "info.json").unlink()
    elif damage == "corrupt info":
        (src / "meta" / "info.json").write_text("{")
    elif damage == "old version":
        _edit_info(src, codebase_version="v1.6")
    elif damage == "no camera":
        info = json.loads((src / "meta" / "info.json").read_text())
        _edit_info(src, features={k: v for k, v in info["features"].items() if v["dtype"] != "video"})
    elif damage == "missing episode":
        settings["episodes"] = (5, 1)
    else:
        info = json.loads((src / "meta" / "info.json").read_text())
        info["features"]["observation.images.front"]["shape"] = [32, 48, 3]
        _edit_info(src, features=info["features"])
    with pytest.raises((ValueError, OSError)) as error:
        _import(src, tmp_path / "rec", **settings)
    assert problem.format(src=src) in str(error.value)
    assert not (tmp_path / "rec").exists() and not (tmp_path / "rec.importing").exists()


@pytest.mark.parametrize("damage", ["truncated video", "missing data file"])
def test_a_failure_in_the_middle_leaves_no_recording(tmp_path, damage):
    src = tmp_path / "src"
    shutil.copytree(LEROBOT_FIXTURES["v2.1 video"], src)
    if damage == "truncated video":
        video = src / "videos/chunk-000/observation.images.front/episode_000002.mp4"
        video.write_bytes(video.read_bytes()[:200])
    else:
        (src / "data/chunk-000/episode_000001.parquet").unlink()
    (tmp_path / "rec").mkdir()  # an empty --out is taken, and left empty
    with pytest.raises((ValueError, OSError)) as error:
        _import(src, tmp_path / "rec")
    assert ("episode_000002.mp4" if damage == "truncated video" else "episode_000001.parquet") in str(error.value)
    assert list((tmp_path / "rec").iterdir()) == [] and not (tmp_path / "rec.importing").exists()


def test_an_existing_recording_is_not_overwritten(tmp_path):
    _import(LEROBOT_FIXTURES["v3.0 images"], tmp_path / "rec")
    before = sorted(p.name for p in (tmp_path / "rec" / "episodes").iterdir())
    with pytest.raises(FileExistsError, match="already exists and is not empty"):
        _import(LEROBOT_FIXTURES["v3.0 images"], tmp_path / "rec", episodes=(0,))
    assert sorted(p.name for p in (tmp_path / "rec" / "episodes").iterdir()) == before
