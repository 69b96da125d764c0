"""Write rendered frames as a video that browsers and the Hugging Face Hub play.

Browsers play H.264 and VP9, not the MPEG-4 Part 2 (``mp4v``) that OpenCV writes by
default. OpenCV's pip wheels often lack an H.264 encoder (it is patent-encumbered) but
carry VP9, so an ``.mp4`` is written with the first codec this OpenCV can open: H.264,
else VP9 (in MP4: Chrome, Firefox and Edge play it), else ``mp4v`` with a warning. A
``.webm`` gets VP9, else VP8. :func:`write_video` says which codec it used.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from sb3_prl.common.errors import ConfigError

# (fourcc, name) in order of preference, per container.
CODECS = {
    ".mp4": (("avc1", "H.264"), ("vp09", "VP9"), ("mp4v", "MPEG-4 Part 2")),
    ".webm": (("VP90", "VP9"), ("VP80", "VP8")),
}
BROWSER_CODECS = ("H.264", "VP9", "VP8")


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence FFmpeg's own messages while codecs are tried (it writes to fd 2 directly)."""
    try:
        saved = os.dup(2)
    except OSError:  # no real stderr (some embedded interpreters)
        yield
        return
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _open_writer(path: Path, fps: float, size: tuple[int, int]) -> tuple[cv2.VideoWriter, str]:
    suffix = path.suffix.lower()
    if suffix not in CODECS:
        raise ConfigError(f"{path}: write a .mp4 or a .webm video, not {suffix or 'no suffix'}")
    with _quiet_stderr():
        for fourcc, name in CODECS[suffix]:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), fps, size)
            if writer.isOpened():
                return writer, name
            writer.release()
    raise RuntimeError(
        f"OpenCV could not open a video writer for {path} with any of {CODECS[suffix]}"
    )


class VideoRecorder:
    """Frames written to a video as they come, so that a long game costs no memory.

    Use it as ``frames=`` of :func:`~sb3_prl.core.evaluation.evaluate_games` (it has
    ``append``), then :meth:`close`: the file is written beside ``path`` and moved there
    whole, so a failure leaves no half-written video. Opened at the first frame, whose
    size every later frame must have.
    """

    def __init__(self, path: str | Path, fps: float = 10.0) -> None:
        self.path, self.fps = Path(path), float(fps)
        self.codec: str | None = None
        self.frames = 0
        self._writer: cv2.VideoWriter | None = None
        self._partial: Path | None = None
        self._size: tuple[int, int] = (0, 0)

    def append(self, frame: np.ndarray) -> None:
        height, width = frame.shape[:2]
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            handle, name = tempfile.mkstemp(
                prefix=f".{self.path.stem}-", suffix=self.path.suffix, dir=self.path.parent
            )
            os.close(handle)
            self._partial, self._size = Path(name), (height, width)
            try:
                self._writer, self.codec = _open_writer(self._partial, self.fps, (width, height))
            except BaseException:
                self.discard()
                raise
        if (height, width) != self._size:
            self.discard()
            raise ValueError(
                f"frame of shape {frame.shape} in a {self._size[0]}x{self._size[1]} video"
            )
        self._writer.write(cv2.cvtColor(np.asarray(frame, dtype=np.uint8), cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> str:
        """Finish the video at ``path``; returns the codec used."""
        if self._writer is None or self._partial is None:
            raise ValueError(f"no frames to write to {self.path}")
        self._writer.release()
        self._writer = None
        try:
            os.chmod(self._partial, 0o644)  # mkstemp's 0600 would hide the video from others
            os.replace(self._partial, self.path)
        finally:
            self.discard()
        codec = str(self.codec)
        if codec not in BROWSER_CODECS:
            warnings.warn(
                f"{self.path}: this OpenCV has no H.264 or VP9 encoder; wrote {codec}, which "
                "browsers and the Hugging Face Hub do not play",
                stacklevel=2,
            )
        return codec

    def discard(self) -> None:
        """Drop the partial file (after a failure); the video at ``path`` is untouched."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._partial is not None:
            self._partial.unlink(missing_ok=True)
            self._partial = None


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10.0) -> str:
    """Encode RGB frames (H, W, 3, uint8) to ``path``; returns the codec used.

    The file is written beside ``path`` and moved there whole, so a failure leaves no
    half-written video.
    """
    recorder = VideoRecorder(path, fps)
    try:
        for frame in frames:
            recorder.append(frame)
        return recorder.close()
    except BaseException:
        recorder.discard()
        raise
