"""Evaluation videos: MP4 files, the overlay, tiled cameras, the contact sheet, and filmed episodes
that are the same as unfilmed ones (at the video size, rendered apart from the observation)."""

from __future__ import annotations

import hashlib

import imageio.v2 as imageio
import numpy as np
import pytest

from fakes.agents import PRESS, TINY, ExpertActionInObs, ExpertAgent, RandomAgent
from fakes.envs import ENV_ID
from latent_gym.evaluation import evaluate, write_video
from latent_gym.evaluation.video import SheetRow, VideoWriter, contact_sheet, draw_overlay, tile_views


def test_writes_a_readable_mp4_even_with_odd_sides(tmp_path):
    frames = [np.full((15, 17, 3), 20 * i, np.uint8) for i in range(5)]
    path = write_video(tmp_path / "clip.mp4", frames, fps=10)
    assert path.stat().st_size > 0 and [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    reader = imageio.get_reader(path)
    try:
        assert reader.get_meta_data()["fps"] == 10
        assert [frame.shape for frame in reader] == [(16, 18, 3)] * 5
    finally:
        reader.close()


def test_rejects_frames_that_are_not_one_size_of_uint8_images(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "a.mp4", [])
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        write_video(tmp_path / "a.mp4", [np.zeros((4, 4, 3), np.uint8), np.zeros((6, 4, 3), np.uint8)])
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ frames, overlay, contact sheet
def _frames(path) -> list[np.ndarray]:
    reader = imageio.get_reader(path)
    try:
        return [frame for frame in reader]  # list(reader) asks for its length, which is inf
    finally:
        reader.close()


def _green(frame: np.ndarray) -> int:
    """Green text pixels in the bottom-right quarter of the bottom band (where "success" goes)."""
    band = frame[-frame.shape[0] // 5 :, frame.shape[1] // 2 :].astype(int)
    return int(((band[..., 1] > 120) & (band[..., 0] < 110) & (band[..., 2] < 110)).sum())


def test_the_overlay_names_the_instruction_and_step_and_success_once_reached():
    frame = np.full((256, 256, 3), 200, np.uint8)
    before = draw_overlay(frame, "press the red button", 3, success=False)
    after = draw_overlay(frame, "press the red button", 4, success=True)
    assert before.shape == frame.shape and frame.max() == 200  # a copy: the frame itself is untouched
    assert _green(before) == 0 and _green(after) > 20
    assert not np.array_equal(before[:20], frame[:20])  # the instruction band
    assert np.array_equal(before[40:200], frame[40:200])  # the scene between the bands is left as it is
    long = draw_overlay(frame, "a very long instruction " * 10, 0, success=False)
    assert long.shape == frame.shape


def test_several_cameras_are_tiled_in_a_grid():
    views = [np.full((8, 8, 3), 50 * i, np.uint8) for i in range(1, 4)]
    assert tile_views(views[:1]) is views[0]
    assert tile_views(views[:2]).shape == (8, 16, 3)
    grid = tile_views(views)
    assert grid.shape == (16, 16, 3) and grid[8:, 8:].max() == 0 and grid[8, 0, 0] == 150  # a blank after the last


def test_the_contact_sheet_has_a_row_per_episode_and_a_few_frames_of_each():
    rows = [
        SheetRow(ix, 1000 + ix, ix == 0, 9, [(step, np.full((40, 40, 3), 10 * step, np.uint8)) for step in range(10)])
        for ix in range(2)
    ]
    sheet = contact_sheet(rows, title="task", frames_per_row=4)
    row_height = 40 + 14 + 4
    assert sheet.shape == (22 + 2 * row_height + 4, 130 + 4 * 44 + 4, 3)
    # Frames 0, 3, 6 and 9 (start to end) of the first row, in their columns.
    top = 22 + 4
    assert [int(sheet[top + 20, 130 + 44 * c + 20, 0]) for c in range(4)] == [0, 30, 60, 90]
    with pytest.raises(ValueError, match="at least one episode"):
        contact_sheet([])


# ------------------------------------------------------------------------------- evaluations
class DigestAgent(ExpertAgent):
    """The expert, remembering a digest of every observation batch it is given."""

    def __init__(self):
        super().__init__()
        self.digests: list[str] = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.digests.append(hashlib.sha256(np.ascontiguousarray(obs["pixels"]).tobytes()).hexdigest())
        return super().predict(obs, state, episode_start, deterministic)


def test_filmed_episodes_are_the_unfilmed_ones_at_the_video_size_and_only_they_render_it(tmp_path, monkeypatch):
    from latent_gym.envs.mujoco_task import MujocoTaskEnv

    views = []
    render_view = MujocoTaskEnv.render_view
    monkeypatch.setattr(MujocoTaskEnv, "render_view", lambda env, size: views.append(size) or render_view(env, size))
    results, digests = [], []
    for videos in (0, 1):
        agent = DigestAgent()
        result = evaluate(
            agent, PRESS, episodes=3, num_envs=2, vectorization_mode="sync", env_kwargs=TINY, video_episodes=videos,
            video_size=64, out=tmp_path / f"videos{videos}", show_progress=False, wrappers=[ExpertActionInObs],
        )  # fmt: skip
        results.append([episode.as_dict() for episode in result.episodes])
        digests.append(agent.digests)
        if not videos:
            assert not views and not (tmp_path / "videos0" / "videos").exists()  # unfilmed: nothing drawn
    assert results[0] == results[1] and digests[0] == digests[1]  # same episodes, same observations
    frames = _frames(result.video_paths[0])
    assert len(frames) == result.episodes[0].length + 1 and frames[0].shape == (64, 64, 3)
    assert views == [64] * len(frames)  # only the filmed sub-env, only while it films
    assert result.contact_sheet == str(tmp_path / "videos1" / "videos" / "contact_sheet.png")
    report = (tmp_path / "videos1" / "report.md").read_text()
    assert "![contact sheet](videos/contact_sheet.png)" in report
    assert "- [episode 0 (seed 1000000, success)](videos/eval_episode_0.mp4)" in report


def test_success_is_drawn_from_the_step_it_is_reached(tmp_path):
    # The fake env succeeds on its last step; it has no render_view, so its render() is scaled up.
    result = evaluate(
        RandomAgent(action_dim=2), f"fakes.envs:{ENV_ID}", episodes=2, num_envs=2, vectorization_mode="sync",
        video_episodes=2, video_size=64, out=tmp_path, show_progress=False,
    )  # fmt: skip
    for episode, path in zip(result.episodes, result.video_paths):
        frames = _frames(path)
        assert episode.success and len(frames) == episode.length + 1 and frames[0].shape == (64, 64, 3)
        assert [_green(frame) > 10 for frame in frames] == [False] * episode.length + [True]


def test_an_aloha_task_with_several_cameras_is_filmed_tiled(tmp_path):
    result = evaluate(
        RandomAgent(action_dim=14), "latent_gym/AlohaTransferCube-v0", episodes=1, num_envs=1, vectorization_mode="sync",
        env_kwargs={"obs_type": "pixels", "image_size": 16, "cameras": ["top", "angle"], "max_episode_steps": 3},
        video_episodes=1, video_size=32, out=tmp_path, show_progress=False,
    )  # fmt: skip
    frames = _frames(result.video_paths[0])
    assert len(frames) == 4 and frames[0].shape == (32, 64, 3)
    assert (tmp_path / "videos" / "contact_sheet.png").is_file()


def test_an_unfinished_episode_leaves_no_partial_video(tmp_path):
    writer = VideoWriter(tmp_path / "clip.mp4", fps=10)
    for _ in range(3):
        writer.add(np.zeros((16, 16, 3), np.uint8))
    writer.abort()
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="video_size must be an integer >= 16"):
        evaluate(RandomAgent(), PRESS, episodes=1, video_episodes=1, video_size=8, out=tmp_path)
