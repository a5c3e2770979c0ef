"""H.264 mp4 writing with the audio track muxed in, through the ffmpeg binary that imageio-ffmpeg ships.

Frames go to ffmpeg's stdin as raw RGB; the result is written to a hidden sibling and moved into place
only when ffmpeg finished cleanly, so a failed or interrupted render never leaves a half-written mp4.
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import FdtoolsError, MissingDependencyError


class RenderError(FdtoolsError, RuntimeError):
    """Rendering or encoding a video failed (the message says which step)."""


def ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError as err:  # pragma: no cover - a core dependency
        raise MissingDependencyError("writing mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg)") from err
    return imageio_ffmpeg.get_ffmpeg_exe()


class Mp4Writer:
    """Write RGB frames of one size to an H.264 (yuv420p) mp4 at ``fps``, optionally muxing 16 kHz mono audio.

    Use as a context manager; the file appears at ``path`` only when the block completes without error.
    """

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float, *, audio: np.ndarray | None = None,
                 audio_rate: int = 16000, crf: int = 20) -> None:
        self.path = Path(path)
        self.width, self.height = int(size[0]), int(size[1])
        if self.width % 2 or self.height % 2:
            raise RenderError(f"{self.path}: frame size {self.width}x{self.height} must be even for yuv420p")
        self.fps = float(fps)
        self.audio = audio
        self.audio_rate = int(audio_rate)
        self.crf = int(crf)
        self.n_frames = 0
        self._gen: Any = None
        self._partial = self.path.with_name(f".{self.path.stem}.{uuid.uuid4().hex[:8]}.partial.mp4")
        self._audio_file: str | None = None

    def __enter__(self) -> "Mp4Writer":
        import imageio_ffmpeg

        self.path.parent.mkdir(parents=True, exist_ok=True)
        audio_args: dict[str, Any] = {}
        if self.audio is not None and len(self.audio):
            import soundfile as sf

            fd, self._audio_file = tempfile.mkstemp(suffix=".wav", prefix="fdtools-render-")
            os.close(fd)
            sf.write(self._audio_file, np.clip(np.asarray(self.audio, np.float32), -1, 1), self.audio_rate, subtype="PCM_16")
            audio_args = {"audio_path": self._audio_file, "audio_codec": "aac"}
        self._gen = imageio_ffmpeg.write_frames(
            str(self._partial), (self.width, self.height), fps=self.fps, codec="libx264", quality=None,
            macro_block_size=1, ffmpeg_log_level="error", output_params=["-crf", str(self.crf), "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"],
            **audio_args)
        self._gen.send(None)
        return self

    def write(self, frame: np.ndarray) -> None:
        if frame.shape != (self.height, self.width, 3):
            raise RenderError(f"{self.path}: frame of shape {frame.shape}, expected {(self.height, self.width, 3)}")
        self._gen.send(np.ascontiguousarray(frame, dtype=np.uint8))
        self.n_frames += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self._gen is not None:
                try:
                    self._gen.close()
                except Exception as err:
                    if exc_type is None:
                        raise RenderError(f"{self.path}: ffmpeg failed ({err})") from err
            if exc_type is None:
                if not self.n_frames:
                    raise RenderError(f"{self.path}: no frame to write")
                os.replace(self._partial, self.path)
        finally:
            self._partial.unlink(missing_ok=True)
            if self._audio_file:
                Path(self._audio_file).unlink(missing_ok=True)


def probe_video(path: str | Path) -> dict[str, Any]:
    """Codec, size, fps, decoded frame count and audio codec of a video file (from ffmpeg itself)."""
    import imageio_ffmpeg

    path = Path(path)
    if not path.is_file():
        raise RenderError(f"{path}: no such video")
    info = subprocess.run([ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr
    video = re.search(r"Stream #\S+.*?: Video: (\w+).*?, (\d+)x(\d+)", info)
    audio = re.search(r"Stream #\S+.*?: Audio: (\w+)[^,]*, (\d+) Hz", info)
    fps = re.search(r"([\d.]+) fps", info)
    if video is None:
        raise RenderError(f"{path}: no video stream ({info.strip().splitlines()[-1] if info.strip() else 'ffmpeg said nothing'})")
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    return {
        "video_codec": video.group(1), "width": int(video.group(2)), "height": int(video.group(3)),
        "fps": float(fps.group(1)) if fps else None, "frames": int(n_frames), "seconds": float(seconds),
        "audio_codec": audio.group(1) if audio else None, "audio_rate": int(audio.group(2)) if audio else None,
    }
