"""MP4 files of dataset frames (LeRobot's camera streams), read and written through imageio-ffmpeg.

imageio-ffmpeg ships an ffmpeg binary with the AV1 decoders (libdav1d, libaom) and encoders
(libsvtav1) and libx264, so LeRobot's default AV1 videos decode without PyAV or a system FFmpeg.
Frames are uint8 (H, W, 3) RGB at the edges, as everywhere in latent_gym.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

VIDEO_CODECS = {"av1": "libsvtav1", "h264": "libx264"}
"""Codec names this module writes -> the ffmpeg encoder that writes them."""
PIXEL_FORMAT = "yuv420p"
"""What LeRobot encodes to (and what every player decodes): colour at half resolution, so lossy."""
KEYFRAME_INTERVAL = 2
"""Frames between keyframes: LeRobot's choice, so a random frame decodes from a keyframe close to it."""


@dataclass(frozen=True)
class VideoStream:
    """What an MP4's first video stream says about itself."""

    codec: str
    """ffmpeg's name of the codec (``av1``, ``h264``, ...)."""
    pixel_format: str
    """Pixel format of the stored frames (``yuv420p``, ...)."""
    width: int
    height: int
    fps: float


def video_stream(path: str | os.PathLike) -> VideoStream:
    """The codec, pixel format, size and frame rate of the MP4 at ``path``; ValueError if ffmpeg cannot read it."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(os.fspath(path))
    try:
        meta = next(reader)
    except (OSError, RuntimeError, StopIteration) as error:
        raise ValueError(f"cannot read the video {path}: {_first_line(error)}") from None
    finally:
        reader.close()
    width, height = meta["source_size"]
    return VideoStream(
        codec=str(meta.get("codec", "")).split(" ")[0],
        pixel_format=str(meta.get("pix_fmt", "")).split("(")[0].strip(),
        width=int(width),
        height=int(height),
        fps=float(meta["fps"]),
    )


def read_video_frames(path: str | os.PathLike, first: int, count: int, fps: float) -> Iterator[np.ndarray]:
    """Frames ``first`` .. ``first + count - 1`` of the constant-rate MP4 at ``path`` (frame k shows
    at k / fps seconds), each (H, W, 3) uint8, one at a time.

    The seek lands half a frame early, so rounding in the container's timestamps cannot skip the
    first wanted frame; ffmpeg decodes from the keyframe before it and drops the frames in between.
    Raises ValueError if the video ends before ``count`` frames.
    """
    import imageio_ffmpeg

    seek = ["-ss", f"{(first - 0.5) / fps:.6f}"] if first > 0 else []
    reader = imageio_ffmpeg.read_frames(os.fspath(path), input_params=seek, output_params=["-frames:v", str(count)])
    delivered = 0
    try:
        try:
            meta = next(reader)
        except (OSError, RuntimeError, StopIteration) as error:
            raise ValueError(f"cannot read the video {path}: {_first_line(error)}") from None
        width, height = meta["size"]
        for raw in reader:
            yield np.frombuffer(raw, np.uint8).reshape(height, width, 3)
            delivered += 1
            if delivered == count:
                break
    except (OSError, RuntimeError) as error:  # ffmpeg failed in the middle: a corrupt file
        raise ValueError(f"cannot decode the video {path}: {_first_line(error)}") from None
    finally:
        reader.close()
    if delivered < count:
        raise ValueError(
            f"the video {path} ends after {first + delivered} frames, but frames {first}..{first + count - 1} were asked for"
        )


class VideoFileWriter:
    """An MP4 at ``path`` encoded frame by frame (uint8 (H, W, 3), one size) at ``fps``.

    ``codec`` is ``av1`` (LeRobot's default, SVT-AV1) or ``h264``; ``crf`` is the constant rate
    factor (lower keeps more detail; 30 is LeRobot's). Both store yuv420p, so frames come back
    close to, not equal to, what went in. H.264 needs even sides. The caller writes into a
    staging folder and renames it: :meth:`close` finishes the file, nothing here renames.
    """

    def __init__(self, path: str | os.PathLike, fps: int, codec: str = "av1", crf: int = 30):
        if codec not in VIDEO_CODECS:
            raise ValueError(f"video codec must be one of {sorted(VIDEO_CODECS)}, got {codec!r}")
        self.path, self.fps, self.codec, self.crf = Path(path), fps, codec, crf
        self.frames = 0
        self._writer = None
        self._shape: tuple[int, ...] | None = None

    def add(self, frame: np.ndarray) -> None:
        if self._writer is None:
            self._open(frame.shape)
        elif frame.shape != self._shape:
            raise ValueError(f"video frames must have one size: {self.path} has {self._shape} frames, got {frame.shape}")
        self._writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        self.frames += 1

    def _open(self, shape: tuple[int, ...]) -> None:
        import imageio_ffmpeg

        height, width = shape[:2]
        if self.codec == "h264" and (height % 2 or width % 2):
            raise ValueError(f"H.264 needs even frame sides, got {width}x{height}; use the av1 codec")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with _quiet_svt():
            self._writer = imageio_ffmpeg.write_frames(
                os.fspath(self.path),
                (width, height),
                fps=self.fps,
                codec=VIDEO_CODECS[self.codec],
                pix_fmt_out=PIXEL_FORMAT,
                macro_block_size=1,
                ffmpeg_log_level="error",
                output_params=["-g", str(KEYFRAME_INTERVAL), "-crf", str(self.crf)],
            )
            self._writer.send(None)  # starts ffmpeg
        self._shape = shape

    def close(self) -> None:
        """Finish the file (ffmpeg flushes its last frames and writes the MP4's index)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()


@contextlib.contextmanager
def _quiet_svt():
    # SVT-AV1 prints its configuration on stderr whatever ffmpeg's log level; SVT_LOG=1 keeps its errors.
    previous = os.environ.get("SVT_LOG")
    if previous is None:
        os.environ["SVT_LOG"] = "1"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("SVT_LOG", None)


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
