"""Video files: H.264 MP4 written frame by frame (PyAV), and frames read back (OpenCV).

OpenCV's pip wheels carry no H.264 encoder, so writing goes through PyAV's bundled libx264 (MP4 that
browsers play, which the map viewer needs). Frames are RGB uint8 everywhere in crowdtrack.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np

from crowdtrack.errors import MAX_FRAMES, InputError
from crowdtrack.io._native import NativeStderr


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


@dataclass(eq=False)
class DecodeReport:
    """What reading a video found out about the file, filled in as its frames are read.

    Attributes:
        path: the video.
        claimed: frames the container's index lists (0 when it does not say).
        read: frames decoded so far.
        damaged: frames during whose decoding the decoder reported errors.
        message: the decoder's first message, if any.
        finished: the reader reached the end of what could be decoded.
    """

    path: Path
    claimed: int
    read: int = 0
    damaged: int = 0
    message: str = ""
    finished: bool = False

    def problem(self) -> str | None:
        """What the user should be told about the file once it has been read (None: nothing).

        >>> DecodeReport(Path("cut.mp4"), claimed=20, read=5, finished=True).problem()
        'the container lists 20 frames, 5 could be decoded (the file is cut short or damaged)'
        """
        parts = []
        if self.finished and self.claimed and self.read < self.claimed:
            parts.append(f"the container lists {self.claimed} frames, {self.read} could be decoded (the file is cut "
                         "short or damaged)")
        if self.damaged:
            said = f": {self.message}" if self.message else ""
            parts.append(f"the decoder reported damaged data in {self.damaged} of {self.read} frames{said}")
        return "; ".join(parts) or None

    def to_dict(self) -> dict[str, object]:
        """The counts, for a run's ``summary.json``."""
        return {"frames_claimed": self.claimed, "frames_decoded": self.read, "frames_damaged": self.damaged,
                "decoder_message": self.message or None}


@dataclass(frozen=True, eq=False)
class VideoFile:
    """An opened video: its rate, the frame count its container claims, its frames (RGB), the report
    of what decoding them found (complete once ``frames`` is exhausted) and the (width, height) of
    its first frame."""

    fps: float
    frame_count: int
    frames: Iterator[np.ndarray]
    report: DecodeReport
    size: tuple[int, int]


def read_frames(path: str | Path) -> Iterator[np.ndarray]:
    """The frames of a video as (H, W, 3) uint8 RGB (see :func:`open_video` for the decoding report).

    Raises:
        InputError: when the file is missing or no frame can be decoded from it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such video file")
    yield from open_video(path).frames


def open_video(path: Path, start: int = 1) -> VideoFile:
    """Open a video file: frames per second, the frame count as the container says, the frames as RGB
    from frame ``start`` on (1-based; the frames before it are decoded but not converted, as a
    resumed run needs).

    The first frame is decoded here, so an unreadable file fails at once. What FFmpeg prints while
    the file is opened and decoded is kept off the terminal (:mod:`crowdtrack.io._native`) and
    counted instead: the returned report says how many frames were decoded of those the container
    lists, and in how many the decoder found damaged data.

    Raises:
        InputError: when no frame can be decoded (with the decoder's reason, e.g. ``moov atom not
            found`` for an MP4 cut before its index).
    """
    import cv2

    if not path.exists():
        raise InputError(path, "no such video file")
    if not path.is_file():
        raise InputError(path, "is a folder, not a video file" if path.is_dir() else "not a regular file")
    native = NativeStderr()
    with native:
        # one decoding thread: FFmpeg's frame threads report damage whenever they get to it, after
        # the read has returned; one thread says it during the read (and costs about 5 % at 1080p)
        capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, 1])
        ok, first = capture.read() if capture.isOpened() else (False, None)
    if not ok:
        with native:
            capture.release()
        native.close()
        reason = f" ({native.first_message})" if native.first_message else ""
        raise InputError(path, f"not a readable video{reason}: no frame could be decoded (is it a video file?)")
    fps = capture.get(cv2.CAP_PROP_FPS)
    fps = fps if math.isfinite(fps) and 0 < fps <= 10_000 else 25.0
    count = capture.get(cv2.CAP_PROP_FRAME_COUNT)
    count = int(count) if math.isfinite(count) and 0 < count <= MAX_FRAMES else 0  # beyond: a damaged index
    report = DecodeReport(path, count, read=1)
    report.damaged, report.message = native.calls_with_output, native.first_message

    def advance(convert: bool) -> tuple[bool, np.ndarray | None]:
        before = native.calls_with_output
        with native:
            ok, frame = capture.read() if convert else (capture.grab(), None)
        if ok:
            report.read += 1
            report.damaged += native.calls_with_output > before
            report.message = report.message or native.first_message
        return ok, frame

    def frames() -> Iterator[np.ndarray]:
        frame, ok = first, True
        try:
            while ok and report.read < start - 1:
                ok, _ = advance(False)
            if start > 1 and ok:
                ok, frame = advance(True)
            while ok:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
                ok, frame = advance(True)
            report.finished = True
        finally:
            with native:
                capture.release()
            native.close()

    return VideoFile(float(fps), count, frames(), report, (int(first.shape[1]), int(first.shape[0])))


def write_image(path: str | Path, rgb: np.ndarray, quality: int = 95) -> None:
    """One RGB frame as a JPEG (or PNG, by the suffix)."""
    import cv2

    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]):
        raise InputError(path, "could not write the image (is the folder there, the suffix .jpg or .png?)")
