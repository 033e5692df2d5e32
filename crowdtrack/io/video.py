"""Video files: H.264 MP4 written frame by frame (PyAV), and frames read back (OpenCV).

OpenCV's pip wheels carry no H.264 encoder, so writing goes through PyAV's bundled libx264 (MP4 that
browsers play, which the map viewer needs). Frames are RGB uint8 everywhere in crowdtrack.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import numpy as np

from crowdtrack.errors import InputError


class VideoWriter:
    """An MP4 (H.264, yuv420p) written as frames arrive; a crash leaves the frames so far readable
    once ``close`` runs (use it as a context manager)."""

    def __init__(self, path: str | Path, width: int, height: int, fps: float, crf: int = 23,
                 preset: str = "veryfast") -> None:
        import av  # imported here: only writing video needs it

        if width % 2 or height % 2:
            raise InputError(path, f"H.264 needs an even frame size, got {width} x {height}")
        self.path = Path(path)
        self._container = av.open(str(self.path), "w")
        self._stream = self._container.add_stream("libx264", rate=_rate(fps))
        self._stream.width, self._stream.height, self._stream.pix_fmt = width, height, "yuv420p"
        # one x264 thread: with several, the same frames gave different files from run to run
        self._stream.options = {"crf": str(crf), "preset": preset, "threads": "1"}
        self._stream.codec_context.thread_count = 1
        self._av = av
        self._count = 0

    def write(self, rgb: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame."""
        import cv2

        # RGB -> YUV 4:2:0 here, not in FFmpeg's scaler, whose output varied between runs
        yuv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YUV_I420)
        frame = self._av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = self._count  # explicit timestamps: the same frames give the same file
        self._count += 1
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def close(self) -> None:
        """Flush the encoder and finish the file."""
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


def _rate(fps: float) -> int | object:
    from fractions import Fraction

    return Fraction(fps).limit_denominator(1001)


def read_frames(path: str | Path) -> Iterator[np.ndarray]:
    """The frames of a video as (H, W, 3) uint8 RGB.

    Raises:
        InputError: when the file is missing or no frame can be decoded from it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such video file")
    yield from open_video(path)[2]


def open_video(path: Path) -> tuple[float, int, Iterator[np.ndarray]]:
    """(frames per second, frame count as the container says, the frames as RGB) of a video file.

    The first frame is decoded here, so an unreadable file fails at once.

    Raises:
        InputError: when no frame can be decoded.
    """
    import cv2

    capture = cv2.VideoCapture(str(path))
    ok, first = capture.read()
    if not ok:
        capture.release()
        raise InputError(path, "not a readable video (no frame could be decoded; is it a video file?)")
    fps = capture.get(cv2.CAP_PROP_FPS) or 25.0
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)

    def frames() -> Iterator[np.ndarray]:
        frame, ok = first, True
        try:
            while ok:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
                ok, frame = capture.read()
        finally:
            capture.release()

    return float(fps), count, frames()


def write_image(path: str | Path, rgb: np.ndarray, quality: int = 95) -> None:
    """One RGB frame as a JPEG (or PNG, by the suffix)."""
    import cv2

    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]):
        raise InputError(path, "could not write the image (is the folder there, the suffix .jpg or .png?)")
