"""Exporting recordings and annotated sets as LeRobotDataset v3.0 folders, and importing them back."""

import json

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest

from fakes.interchange import LEROBOT_FIXTURES, TASKS, assert_close_frames
from latent_gym.data import load_episodes
from latent_gym.data.annotation import ANNOTATION_FILE, ANNOTATION_FORMAT, ANNOTATION_VERSION, LATENTS_DIR
from latent_gym.data.importing import ImportConfig, import_dataset
from latent_gym.data.lerobot_export import ExportConfig, export_lerobot
from latent_gym.data.minari_io import EpisodeInfo, episode_sources, write_episode


def _export(data, out, **settings):
    return export_lerobot(ExportConfig(data=str(data), out=str(out), show_progress=False, **settings))


def _import(src, out, **settings):
    return import_dataset(ImportConfig(src=str(src), out=str(out), source_format="lerobot", show_progress=False, **settings))


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """The v3.0 PNG fixture imported: 3 labelled episodes with states, rewards, success and two instructions."""
    root = tmp_path_factory.mktemp("export")
    _import(LEROBOT_FIXTURES["v3.0 images"], root / "rec")
    return root / "rec"


def _assert_same_episodes(got: list[dict], expected: list[dict], exact: bool = True) -> None:
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        if exact:
            np.testing.assert_array_equal(a["pixels"], b["pixels"])
        else:
            assert_close_frames(a["pixels"], b["pixels"])
        for key in ("actions", "state", "rewards", "is_success", "terminations", "truncations"):
            assert (key in a) == (key in b), key
            if key in b:
                np.testing.assert_array_equal(a[key], b[key].astype(a[key].dtype), err_msg=key)
        assert a["instruction"] == b["instruction"] and a["camera"] == b["camera"]


def test_png_export_then_import_gives_the_recording_back_bit_for_bit(recording, tmp_path):
    result = _export(recording, tmp_path / "lerobot")
    assert (result.episodes, result.frames, result.fps, result.kind) == (3, 25, 10, "recording")
    _import(tmp_path / "lerobot", tmp_path / "back")
    _assert_same_episodes(load_episodes(tmp_path / "back"), load_episodes(recording))


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_mp4_export_then_import_keeps_frames_within_the_tolerance_and_the_rest_exactly(recording, tmp_path, codec):
    _export(recording, tmp_path / "lerobot", frames=codec)
    assert (tmp_path / "lerobot/videos/observation.images.front/chunk-000/file-000.mp4").is_file()
    result = _import(tmp_path / "lerobot", tmp_path / "back")
    assert result.dataset.frame_encoding == codec and result.dataset.lossy_frames
    _assert_same_episodes(load_episodes(tmp_path / "back"), load_episodes(recording), exact=False)


def test_the_folder_has_lerobots_v3_layout(recording, tmp_path):
    out = tmp_path / "lerobot"
    _export(recording, out, frames="av1", robot_type="square")
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10 and info["robot_type"] == "square"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 25, 2)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    features = info["features"]
    assert list(features) == [
        "observation.images.front", "observation.state", "action", "next.reward", "next.done", "next.success",
        "timestamp", "frame_index", "episode_index", "index", "task_index",
    ]  # fmt: skip
    camera = features["observation.images.front"]
    assert camera["dtype"] == "video" and camera["shape"] == [32, 32, 3] and camera["names"] == ["height", "width", "channels"]
    assert camera["info"]["video.codec"] == "av1" and camera["info"]["video.pix_fmt"] == "yuv420p"
    assert features["action"] == {"dtype": "float32", "shape": [2], "names": ["action_0", "action_1"]}
    assert features["next.success"] == {"dtype": "bool", "shape": [1], "names": None}
    assert info["latent_gym"]["kind"] == "recording" and info["latent_gym"]["imported_from"]["format"] == "lerobot"
    # tasks: pandas' index is the task text (LeRobot reads the file with pandas.read_parquet)
    tasks = pq.read_table(out / "meta/tasks.parquet")
    pandas = json.loads(tasks.schema.metadata[b"pandas"])
    assert tasks.column(pandas["index_columns"][0]).to_pylist() == list(TASKS) and tasks.column("task_index").to_pylist() == [
        0,
        1,
    ]
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["episode_index"], e["length"], e["dataset_from_index"], e["dataset_to_index"]) for e in episodes] == [
        (0, 8, 0, 8), (1, 10, 8, 18), (2, 7, 18, 25),
    ]  # fmt: skip
    assert [e["videos/observation.images.front/from_timestamp"] for e in episodes] == [0.0, 0.8, 1.8]
    assert episodes[1]["tasks"] == [TASKS[1]] and episodes[0]["stats/observation.images.front/mean"][0] != [[0.0]]
    rows = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert rows.num_rows == 25 and rows.column("index").to_pylist() == list(range(25))
    assert rows.schema.field("action").type.list_size == 2
    stats = json.loads((out / "meta/stats.json").read_text())
    assert set(stats) == set(features) and stats["action"]["count"] == [25]
    assert set(stats["action"]) == {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    assert np.array(stats["observation.images.front"]["mean"]).shape == (3, 1, 1)
    # The last row of an episode repeats its last action; its reward is 0 and it is done.
    last = rows.slice(7, 1).to_pylist()[0]
    assert last["action"] == rows.slice(6, 1).to_pylist()[0]["action"] and last["next.reward"] == 0 and last["next.done"]


def test_an_annotated_set_exports_its_latents_as_a_feature(tmp_path):
    _import(LEROBOT_FIXTURES["v3.0 images"], tmp_path / "videos", no_actions=True)
    annotation = tmp_path / "annotation"
    (annotation / LATENTS_DIR).mkdir(parents=True)
    rng = np.random.default_rng(0)
    latents = {}
    for source in episode_sources(tmp_path / "videos"):
        latents[source.path.name] = rng.normal(size=(source.num_steps, 3)).astype(np.float32)
        np.save(annotation / LATENTS_DIR / f"{source.path.name}.npy", latents[source.path.name])
    lam = {"path": "lam", "config_hash": "c", "weights_sha256": "w", "latent_dim": 3, "paradigm": "lapo", "regularizer": "ae"}
    header = {
        "format": ANNOTATION_FORMAT,
        "version": ANNOTATION_VERSION,
        "source": str(tmp_path / "videos"),
        "lam": lam,
        "episodes": 3,
    }
    (annotation / ANNOTATION_FILE).write_text(json.dumps(header))
    result = _export(annotation, tmp_path / "lerobot")
    assert result.kind == "annotation" and "latent_action" in result.features and "action" not in result.features
    info = json.loads((tmp_path / "lerobot/meta/info.json").read_text())
    assert info["features"]["latent_action"]["shape"] == [3] and info["latent_gym"]["lam"] == lam
    rows = pq.read_table(tmp_path / "lerobot/data/chunk-000/file-000.parquet")
    exported = np.array(rows.column("latent_action").to_pylist(), np.float32)
    starts = np.cumsum([0] + [len(z) + 1 for z in latents.values()])
    for start, z in zip(starts, latents.values()):
        np.testing.assert_array_equal(exported[start : start + len(z)], z)
        np.testing.assert_array_equal(exported[start + len(z)], z[-1])  # the last frame repeats the last latent


def _one_episode_recording(root, env_id):
    info = EpisodeInfo(env_id=env_id, task_id=env_id, camera="front", image_shape=(9, 9, 3), action_dim=2)
    write_episode(
        root,
        pixels=np.zeros((3, 9, 9, 3), np.uint8),
        actions=np.zeros((2, 2), np.float32),
        rewards=np.zeros(2),
        terminations=np.array([False, True]),
        truncations=np.zeros(2, bool),
        is_success=np.zeros(3, bool),
        seed=0,
        info=info,
        action_space=gym.spaces.Box(-1, 1, (2,), np.float32),
    )
    return root


def test_the_frame_rate_comes_from_the_env_or_the_flag(tmp_path):
    import latent_gym  # noqa: F401 - registers the latent_gym/ ids

    franka = _one_episode_recording(tmp_path / "franka", "latent_gym/FrankaLiftCube-v0")
    assert _export(franka, tmp_path / "franka-lerobot").fps == 20  # the task's metadata["render_fps"]
    unknown = _one_episode_recording(tmp_path / "unknown", "NotRegistered-v0")
    with pytest.raises(ValueError, match="does not say its frame rate .* pass --fps N"):
        _export(unknown, tmp_path / "unknown-lerobot")
    assert not (tmp_path / "unknown-lerobot").exists()
    assert _export(unknown, tmp_path / "unknown-lerobot", fps=15).fps == 15


def test_a_failure_in_the_middle_leaves_no_folder(tmp_path):
    odd = _one_episode_recording(tmp_path / "odd", "NotRegistered-v0")  # 9x9 frames: H.264 needs even sides
    (tmp_path / "lerobot").mkdir()
    with pytest.raises(ValueError, match="H.264 needs even frame sides, got 9x9"):
        _export(odd, tmp_path / "lerobot", frames="h264", fps=10)
    assert list((tmp_path / "lerobot").iterdir()) == [] and not (tmp_path / "lerobot.exporting").exists()


@pytest.mark.parametrize(
    "case, problem",
    [
        ("missing data", "no recording or annotation at {tmp}/nowhere: the path does not exist"),
        ("existing out", "--out {tmp}/taken already exists and is not empty; choose a new folder"),
        ("bad frames", "frames must be one of ['png', 'av1', 'h264'], got 'jpeg'"),
        ("bad format", "to must be one of ['lerobot'], got 'rlds'"),
    ],
)
def test_bad_input_is_refused_before_anything_is_written(recording, tmp_path, case, problem):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    settings = {
        "missing data": dict(data=tmp_path / "nowhere", out=tmp_path / "out"),
        "existing out": dict(data=recording, out=tmp_path / "taken"),
        "bad frames": dict(data=recording, out=tmp_path / "out", frames="jpeg"),
        "bad format": dict(data=recording, out=tmp_path / "out", to="rlds"),
    }[case]
    with pytest.raises((ValueError, OSError)) as error:
        _export(**settings)
    assert str(error.value) == problem.format(tmp=tmp_path)
    assert not (tmp_path / "out").exists() and (tmp_path / "taken" / "file").read_text() == "x"
