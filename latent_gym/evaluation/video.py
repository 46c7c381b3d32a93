"""MP4 videos of evaluation episodes (H.264 through imageio-ffmpeg), each written atomically.

Frames come from the observation (``obs["pixels"]``, the first camera when there are several, or an
observation that is itself an image) or, for envs without pixel observations, from
``env.render()`` (the evaluator then makes the env with ``render_mode="rgb_array"``). A video holds
the reset frame and one frame per step, the final one included, at ``metadata["render_fps"]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

from latent_gym.atomic_files import write_files_together

DEFAULT_FPS = 20
"""Frame rate of videos of envs whose metadata declares no ``render_fps``."""


def write_video(path: str | Path, frames, fps: float = DEFAULT_FPS) -> Path:
    """Write ``frames`` (a sequence of HxWx3 uint8 images of one size) as an H.264 MP4 at ``path``.

    Frames of odd width or height are padded by one black row or column (H.264 in yuv420p needs
    even sides). The file appears complete or not at all (written beside it, then renamed).
    """
    import imageio_ffmpeg

    frames = [np.asarray(frame) for frame in frames]
    if not frames:
        raise ValueError(f"no frames to write to {str(path)!r}")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3 or frames[0].dtype != np.uint8 or any(f.shape != shape for f in frames):
        raise ValueError(f"video frames must be HxWx3 uint8 images of one size, got first {shape} {frames[0].dtype}")
    height, width = shape[0] + shape[0] % 2, shape[1] + shape[1] % 2
    if fps is None or not fps > 0:
        raise ValueError(f"fps must be a positive number, got {fps!r}")

    def write(temporary: Path) -> None:
        # The temporary name has no .mp4 suffix, so the container is named (-f mp4).
        writer = imageio_ffmpeg.write_frames(
            str(temporary), (width, height), fps=fps, codec="libx264", macro_block_size=1, output_params=["-f", "mp4"]
        )
        writer.send(None)
        try:
            for frame in frames:
                if frame.shape[:2] != (height, width):
                    frame = np.pad(frame, ((0, height - frame.shape[0]), (0, width - frame.shape[1]), (0, 0)))
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()

    path = Path(path)
    write_files_together({path: write})
    return path


def _first_camera(space: spaces.Space, pixels_key: str = "pixels") -> str | None:
    if isinstance(space, spaces.Dict) and pixels_key in space.spaces and isinstance(space[pixels_key], spaces.Dict):
        return next(iter(space[pixels_key].spaces))
    return None


class EpisodeVideos:
    """Films the first ``count`` episodes of an evaluation, whichever sub-envs run them.

    ``start(env_ix, episode_ix, obs)`` at the episode's reset, ``add(obs)`` after every vector
    step, ``finish(env_ix)`` when it ends (writes ``folder/eval_episode_<episode_ix>.mp4``).
    """

    def __init__(self, envs, folder: str | Path, count: int, fps: float | None = None):
        from latent_gym.wrappers.transitions import FrameSource  # torch: imported only when filming

        self.source = FrameSource(envs, camera=_first_camera(envs.single_observation_space), vector=True)
        self.folder, self.count = Path(folder), int(count)
        self.fps = fps or envs.metadata.get("render_fps") or DEFAULT_FPS
        self._frames: dict[int, tuple[int, list[np.ndarray]]] = {}  # env_ix -> (episode_ix, frames)
        self.written: dict[int, Path] = {}
        """Videos written so far, by episode index."""

    @property
    def filming(self) -> bool:
        """Whether some sub-env's episode is being filmed."""
        return bool(self._frames)

    def start(self, env_ix: int, episode_ix: int, obs) -> None:
        """Start filming ``episode_ix`` in sub-env ``env_ix`` if it is one of the first ``count``."""
        self._frames.pop(env_ix, None)
        if episode_ix < self.count:
            self._frames[env_ix] = (episode_ix, [])
            self.add(obs, only=env_ix)

    def add(self, obs, only: int | None = None) -> None:
        """Append the current frame of every filmed sub-env (or of sub-env ``only``)."""
        if not self._frames:
            return
        frames = self.source.frames(obs)
        for env_ix, (_, episode_frames) in self._frames.items():
            if only is None or env_ix == only:
                episode_frames.append(np.array(frames[env_ix], dtype=np.uint8, copy=True))

    def finish(self, env_ix: int) -> Path | None:
        """Write the video of the episode sub-env ``env_ix`` just ended; its path, or None if not filmed."""
        if env_ix not in self._frames:
            return None
        episode_ix, frames = self._frames.pop(env_ix)
        self.written[episode_ix] = write_video(self.folder / f"eval_episode_{episode_ix}.mp4", frames, self.fps)
        return self.written[episode_ix]

    @property
    def paths(self) -> list[Path]:
        """The written videos in episode order."""
        return [self.written[ix] for ix in sorted(self.written)]
