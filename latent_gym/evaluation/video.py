"""MP4 videos of evaluation episodes (H.264 through imageio-ffmpeg) and a contact sheet of them.

Videos are rendered apart from the observations: :class:`RenderVideoFrames` wraps each sub-env and,
only while the evaluator films that sub-env, adds ``info["video_frame"]``: the observed cameras at
the video size (latent_gym tasks draw them with a second renderer, :meth:`MujocoTaskEnv.render_view`;
several cameras are tiled), or ``env.render()`` scaled to that height for other envs. So the policy
sees what it always sees, the episodes are the same with and without videos, and sub-envs that are
not filmed render nothing more. A video holds the reset frame and one frame per step, the final one
included, at ``metadata["render_fps"]``, each with an overlay: the instruction, the step and
"success" once the episode has succeeded. ``videos/contact_sheet.png`` shows a few frames of every
filmed episode, start to end, with its seed and outcome.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from latent_gym.atomic_files import write_files_together

DEFAULT_FPS = 20
"""Frame rate of videos of envs whose metadata declares no ``render_fps``."""
DEFAULT_VIDEO_SIZE = 256
"""Height in pixels of the videos' frames (a camera's square view; tiled cameras are wider)."""
VIDEO_FRAME_KEY = "video_frame"
"""The info key :class:`RenderVideoFrames` puts each filmed frame under."""
FILMING_ATTR = "records_video_frames"
"""The :class:`RenderVideoFrames` attribute that switches its frames on (set per sub-env with ``set_attr``)."""
CONTACT_SHEET = "contact_sheet.png"
SHEET_FRAMES = 6
"""Frames per contact-sheet row, evenly spaced from the reset frame to the last."""
THUMB_HEIGHT = 96
"""Height of a contact-sheet frame in pixels."""

_WHITE, _GREEN, _RED, _INK = (255, 255, 255), (40, 220, 60), (200, 30, 30), (20, 20, 20)


def _check_frame(frame: np.ndarray, shape: tuple[int, ...] | None, where: str) -> None:
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8 or (shape is not None and frame.shape != shape):
        raise ValueError(f"video frames must be HxWx3 uint8 images of one size, got {frame.shape} {frame.dtype} {where}")


class VideoWriter:
    """An H.264 MP4 written frame by frame beside ``path`` and renamed into place by :meth:`close`.

    Frames of odd width or height are padded by one black row or column (H.264 in yuv420p needs
    even sides). The file appears complete or not at all; :meth:`abort` drops a partial one.
    """

    def __init__(self, path: str | Path, fps: float = DEFAULT_FPS):
        if fps is None or not fps > 0:
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        self.path, self.fps = Path(path), fps
        self.temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self.frames = 0
        self._writer = None
        self._shape: tuple[int, ...] | None = None

    def add(self, frame) -> None:
        frame = np.asarray(frame)
        _check_frame(frame, self._shape, f"(frame {self.frames}, the first was {self._shape})" if self._shape else "")
        if self._writer is None:
            import imageio_ffmpeg

            self._shape = frame.shape
            self.path.parent.mkdir(parents=True, exist_ok=True)
            height, width = frame.shape[0] + frame.shape[0] % 2, frame.shape[1] + frame.shape[1] % 2
            # The temporary name has no .mp4 suffix, so the container is named (-f mp4); "veryfast"
            # halves libx264's CPU time per frame against its default for ~5 % larger files.
            self._writer = imageio_ffmpeg.write_frames(
                str(self.temporary),
                (width, height),
                fps=self.fps,
                codec="libx264",
                macro_block_size=1,
                output_params=["-f", "mp4", "-preset", "veryfast"],
            )
            self._writer.send(None)
        if frame.shape[0] % 2 or frame.shape[1] % 2:
            frame = np.pad(frame, ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0)))
        try:
            self._writer.send(np.ascontiguousarray(frame))
        except BaseException:
            self.abort()
            raise
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and move it to ``path``; returns ``path``."""
        if self._writer is None:
            raise ValueError(f"no frames to write to {str(self.path)!r}")
        try:
            self._writer.close()
        except BaseException:
            self.abort()
            raise
        self._writer = None
        os.replace(self.temporary, self.path)
        return self.path

    def abort(self) -> None:
        """Stop writing and remove the partial file (nothing appears at ``path``)."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.close()
            except Exception:  # a broken ffmpeg pipe: the partial file goes anyway
                pass
        self.temporary.unlink(missing_ok=True)


def write_video(path: str | Path, frames, fps: float = DEFAULT_FPS) -> Path:
    """Write ``frames`` (a sequence of HxWx3 uint8 images of one size) as an H.264 MP4 at ``path``.

    Odd sides are padded to even ones; the file appears complete or not at all (see :class:`VideoWriter`).
    """
    frames = [np.asarray(frame) for frame in frames]
    if not frames:
        raise ValueError(f"no frames to write to {str(path)!r}")
    for frame in frames:  # all checked before the file is started
        _check_frame(frame, frames[0].shape, f"(the first is {frames[0].shape} {frames[0].dtype})")
    writer = VideoWriter(path, fps)
    for frame in frames:
        writer.add(frame)
    return writer.close()


# ----------------------------------------------------------------------------- frames to film
def tile_views(views: Sequence[np.ndarray]) -> np.ndarray:
    """One image of several same-sized camera views: a grid of ceil(sqrt(n)) columns, blanks after the last."""
    views = [np.asarray(view) for view in views]
    if len(views) == 1:
        return views[0]
    columns = math.ceil(math.sqrt(len(views)))
    rows = math.ceil(len(views) / columns)
    height, width = views[0].shape[:2]
    grid = np.zeros((rows * height, columns * width, 3), np.uint8)
    for i, view in enumerate(views):
        row, column = divmod(i, columns)
        grid[row * height : (row + 1) * height, column * width : (column + 1) * width] = view
    return grid


def resize_to_height(image: np.ndarray, height: int) -> np.ndarray:
    """``image`` scaled to ``height`` rows, its aspect ratio kept."""
    import cv2

    if image.shape[0] == height:
        return image
    width = max(1, round(image.shape[1] * height / image.shape[0]))
    interpolation = cv2.INTER_AREA if height < image.shape[0] else cv2.INTER_LINEAR
    return cv2.resize(image, (width, height), interpolation=interpolation)


def check_video_size(size) -> int:
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 16:
        raise ValueError(f"video_size must be an integer >= 16 (pixels), got {size!r}")
    return int(size)


class RenderVideoFrames(gym.Wrapper):
    """Adds ``info["video_frame"]`` (HxWx3 uint8, ``size`` rows) at every reset and step while
    ``records_video_frames`` is True; adds nothing and draws nothing while it is False (the default).

    A latent_gym task draws its observed cameras at ``size`` px with its second renderer
    (``render_view``), tiled where it observes several; another env's ``render()`` (made with
    ``render_mode="rgb_array"``) is scaled to ``size`` rows. Observations are untouched.
    """

    def __init__(self, env: gym.Env, size: int = DEFAULT_VIDEO_SIZE):
        super().__init__(env)
        self.size = check_video_size(size)
        self.records_video_frames = False

    def video_frame(self) -> np.ndarray:
        """The current view at the video size."""
        render_view = getattr(self.env.unwrapped, "render_view", None)
        if callable(render_view):
            return tile_views(list(render_view(self.size).values()))
        from latent_gym.envs.rendering import gymnasium_mujoco_renderer, gymnasium_render

        image = gymnasium_render(self.env) if gymnasium_mujoco_renderer(self.env) is not None else self.env.render()
        if image is None:
            raise ValueError(
                f"{self.env} has no render_view and its render() returned None: make it with render_mode='rgb_array' to film it"
            )
        return resize_to_height(np.asarray(image, dtype=np.uint8), self.size)

    def _with_frame(self, info: dict) -> dict:
        return {**info, VIDEO_FRAME_KEY: self.video_frame()} if self.records_video_frames else info

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._with_frame(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._with_frame(info)


# ------------------------------------------------------------------------------------ overlay
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


def _text_scale(height: int) -> float:
    # About 9 px capitals at 256 px; below ~128 px text is small but still marks success.
    return max(0.25, 0.4 * height / 256)


def _fit(text: str, width: int, scale: float) -> str:
    """``text``, cut short with '...' where it is wider than ``width`` pixels."""
    import cv2

    if cv2.getTextSize(text, _FONT, scale, 1)[0][0] <= width:
        return text
    while text and cv2.getTextSize(text + "...", _FONT, scale, 1)[0][0] > width:
        text = text[:-1]
    return text.rstrip() + "..."


def draw_overlay(frame: np.ndarray, instruction: str, step: int, success: bool) -> np.ndarray:
    """A copy of ``frame`` with the instruction along the top, ``step N`` bottom left and, once
    ``success``, "success" bottom right (green), on darkened bands so they read on any scene."""
    import cv2

    image = np.array(frame, dtype=np.uint8, copy=True)
    height, width = image.shape[:2]
    scale = _text_scale(min(height, width))
    (_, text_height), baseline = cv2.getTextSize("Ag", _FONT, scale, 1)
    pad = max(2, text_height // 3)
    band = text_height + baseline + 2 * pad
    image[:band] //= 2
    image[height - band :] //= 2
    if instruction:
        cv2.putText(
            image, _fit(instruction, width - 2 * pad, scale), (pad, pad + text_height), _FONT, scale, _WHITE, 1, cv2.LINE_AA
        )
    bottom = height - pad - baseline
    cv2.putText(image, f"step {step}", (pad, bottom), _FONT, scale, _WHITE, 1, cv2.LINE_AA)
    if success:
        label_width = cv2.getTextSize("success", _FONT, scale, 1)[0][0]
        cv2.putText(image, "success", (width - pad - label_width, bottom), _FONT, scale, _GREEN, 1, cv2.LINE_AA)
    return image


# ------------------------------------------------------------------------------ contact sheet
@dataclass
class SheetRow:
    """One filmed episode on the contact sheet."""

    episode_ix: int
    seed: int
    success: bool
    length: int
    frames: list[tuple[int, np.ndarray]] = field(default_factory=list)
    """(step, thumbnail) of every frame; :func:`contact_sheet` picks a few."""
    instruction: str = ""


def contact_sheet(rows: Sequence[SheetRow], title: str = "", frames_per_row: int = SHEET_FRAMES) -> np.ndarray:
    """An RGB image: ``title``, then per row the episode, seed and outcome beside ``frames_per_row``
    of its frames evenly spaced from the first to the last, each captioned with its step."""
    import cv2

    if not rows:
        raise ValueError("a contact sheet needs at least one episode")
    gap, label_width, caption = 4, 130, 14
    picked = []
    for row in rows:
        count = min(frames_per_row, len(row.frames))
        picks = sorted(set(np.round(np.linspace(0, len(row.frames) - 1, count)).astype(int).tolist()))
        picked.append([row.frames[i] for i in picks])
    thumb_height = max(image.shape[0] for frames in picked for _, image in frames)
    thumb_width = max(image.shape[1] for frames in picked for _, image in frames)
    row_height = thumb_height + caption + gap
    title_height = 22 if title else 0
    width = label_width + frames_per_row * (thumb_width + gap) + gap
    sheet = np.full((title_height + len(rows) * row_height + gap, width, 3), 250, np.uint8)
    if title:
        cv2.putText(sheet, _fit(title, width - 2 * gap, 0.5), (gap, 16), _FONT, 0.5, _INK, 1, cv2.LINE_AA)
    for r, (row, frames) in enumerate(zip(rows, picked)):
        top = title_height + r * row_height + gap
        lines = [
            (f"episode {row.episode_ix}", _INK),
            (f"seed {row.seed}", _INK),
            ("success" if row.success else "failure", (20, 140, 40) if row.success else _RED),
            (f"{row.length} steps", _INK),
        ]
        for i, (text, colour) in enumerate(lines):
            cv2.putText(sheet, text, (gap, top + 14 + 16 * i), _FONT, 0.42, colour, 1, cv2.LINE_AA)
        for c, (step, image) in enumerate(frames):
            left = label_width + c * (thumb_width + gap)
            sheet[top : top + image.shape[0], left : left + image.shape[1]] = image
            cv2.putText(sheet, f"step {step}", (left, top + thumb_height + 11), _FONT, 0.35, _INK, 1, cv2.LINE_AA)
    return sheet


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """An RGB image as a PNG, written whole or not at all."""
    import cv2

    ok, data = cv2.imencode(".png", np.ascontiguousarray(image[..., ::-1]))
    if not ok:
        raise ValueError(f"could not encode a {image.shape} image as PNG")
    path = Path(path)
    write_files_together({path: lambda temporary: temporary.write_bytes(data.tobytes())})
    return path


# ----------------------------------------------------------------------------- the recorder
@dataclass
class _Filming:
    episode_ix: int  # its number in the whole seed list
    instruction: str
    writer: VideoWriter
    thumbnails: list[tuple[int, np.ndarray]] = field(default_factory=list)


class EpisodeVideos:
    """Films the first ``count`` episodes of an evaluation, whichever sub-envs run them.

    ``envs`` must be wrapped in :class:`RenderVideoFrames` (``make_eval_envs(video_size=...)``).
    The rollout calls ``film(episode_of)`` before each reset (switches the frames of exactly the
    sub-envs that will run a filmed episode), ``start(env_ix, episode_ix, info, instruction)`` at
    the episode's reset, ``add(info, steps, successes)`` after every vector step and
    ``finish(env_ix, result)`` when it ends (writes ``folder/eval_episode_<number>.mp4``);
    :meth:`write_contact_sheet` once all are done, :meth:`close` in any case.

    ``numbers`` gives each episode of the rollout's list its number in the task's whole seed list
    (a shard runs part of it); an episode is filmed when its number is below ``count``, so the
    shards of an evaluation film the episodes the unsharded run films. Default: its index.
    """

    def __init__(
        self,
        envs,
        folder: str | Path,
        count: int,
        fps: float | None = None,
        title: str = "",
        numbers: Sequence[int] | None = None,
    ):
        try:
            envs.get_attr(FILMING_ATTR)
        except AttributeError:
            raise TypeError(
                "EpisodeVideos films envs wrapped in RenderVideoFrames: make them with make_eval_envs(..., video_size=256)"
            ) from None
        self.envs, self.folder, self.count, self.title = envs, Path(folder), int(count), title
        self.numbers = None if numbers is None else np.asarray(numbers, dtype=int)
        self.fps = fps or envs.metadata.get("render_fps") or DEFAULT_FPS
        self._switched_on = np.zeros(envs.num_envs, dtype=bool)
        self._filming: dict[int, _Filming] = {}  # env_ix -> its filmed episode
        self.written: dict[int, Path] = {}
        """Videos written so far, by episode number."""
        self.rows: dict[int, SheetRow] = {}
        """Contact-sheet rows of the written videos, by episode number."""

    @property
    def filming(self) -> bool:
        """Whether some sub-env's episode is being filmed."""
        return bool(self._filming)

    def _number(self, episode_ix):
        """The episode's number in the whole seed list (its index where no ``numbers`` were given)."""
        return episode_ix if self.numbers is None else self.numbers[episode_ix]

    def film(self, episode_of: np.ndarray) -> None:
        """Switch frames on in the sub-envs whose episode (``episode_of[k]``, -1 idle) is filmed, off elsewhere."""
        episode_of = np.asarray(episode_of)
        running = episode_of >= 0
        wanted = running & (self._number(np.where(running, episode_of, 0)) < self.count)
        if not np.array_equal(wanted, self._switched_on):
            self.envs.set_attr(FILMING_ATTR, [bool(on) for on in wanted])
            self._switched_on = wanted

    def _frame(self, info: dict, env_ix: int) -> np.ndarray:
        mask = info.get(f"_{VIDEO_FRAME_KEY}")
        if VIDEO_FRAME_KEY not in info or mask is None or not mask[env_ix]:
            raise RuntimeError(f"sub-env {env_ix} gave no info[{VIDEO_FRAME_KEY!r}]: call film() before its reset")
        return np.asarray(info[VIDEO_FRAME_KEY][env_ix], dtype=np.uint8)

    def _add(self, filming: _Filming, frame: np.ndarray, step: int, success: bool) -> None:
        filming.writer.add(draw_overlay(frame, filming.instruction, step, success))
        filming.thumbnails.append((step, resize_to_height(frame, min(THUMB_HEIGHT, frame.shape[0]))))

    def start(self, env_ix: int, episode_ix: int, info: dict, instruction: str = "") -> None:
        """Start filming ``episode_ix`` in sub-env ``env_ix`` (its reset ``info``) if it is one of the first ``count``."""
        dropped = self._filming.pop(env_ix, None)
        if dropped is not None:
            dropped.writer.abort()
        number = int(self._number(episode_ix))
        if number < self.count:
            path = self.folder / f"eval_episode_{number}.mp4"
            self._filming[env_ix] = _Filming(number, instruction, VideoWriter(path, self.fps))
            self._add(self._filming[env_ix], self._frame(info, env_ix), 0, False)

    def add(self, info: dict, steps: Sequence[int], successes: Sequence[bool]) -> None:
        """Append the frame of every filmed sub-env after a step: its episode's ``steps[k]`` and ``successes[k]`` so far."""
        for env_ix, filming in self._filming.items():
            self._add(filming, self._frame(info, env_ix), int(steps[env_ix]), bool(successes[env_ix]))

    def finish(self, env_ix: int, result=None) -> Path | None:
        """Write the video of the episode sub-env ``env_ix`` just ended; its path, or None if not filmed.

        ``result`` (its :class:`~latent_gym.evaluation.results.EpisodeResult`) puts it on the contact sheet.
        """
        filming = self._filming.pop(env_ix, None)
        if filming is None:
            return None
        path = self.written[filming.episode_ix] = filming.writer.close()
        if result is not None:
            self.rows[filming.episode_ix] = SheetRow(
                filming.episode_ix, result.seed, result.success, result.length, filming.thumbnails, filming.instruction
            )
        return path

    def write_contact_sheet(self) -> Path | None:
        """``folder/contact_sheet.png`` of the filmed episodes (None if none was filmed)."""
        if not self.rows:
            return None
        rows = [self.rows[ix] for ix in sorted(self.rows)]
        instructions = {row.instruction for row in rows}
        title = f'{self.title}: "{instructions.pop()}"' if len(instructions) == 1 and rows[0].instruction else self.title
        return write_png(self.folder / CONTACT_SHEET, contact_sheet(rows, title))

    def close(self) -> None:
        """Drop the videos of episodes that did not end (an interrupted evaluation leaves no partial MP4)."""
        for filming in self._filming.values():
            filming.writer.abort()
        self._filming.clear()

    @property
    def paths(self) -> list[Path]:
        """The written videos in episode order."""
        return [self.written[ix] for ix in sorted(self.written)]
