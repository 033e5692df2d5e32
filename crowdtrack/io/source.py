"""Where frames come from: a video file, a folder of numbered images, or a live stream.

``open_source(spec)`` picks by the spec: a URL (``rtsp://``, ``rtmp://``, ``udp://``, ``http(s)://``,
``srt://``: a drone's ground station relaying its feed) is read live; an existing folder is read as
its images in frame order (DroneCrowd ships sequences as numbered JPEGs); anything else must be a
video file OpenCV's FFmpeg decodes (MP4, MOV, AVI, MKV; H.264 and the H.265 of DJI footage).

Frames are RGB uint8, numbered from 1. A live source never falls behind: a reader thread keeps
only the newest frame, and the frames the consumer was too slow to take are counted in
``dropped`` rather than buffered without bound.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.video import open_video

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
_URL = re.compile(r"^(rtsp|rtsps|rtmp|udp|tcp|http|https|srt)://", re.IGNORECASE)


@dataclass(eq=False)
class FrameSource:
    """An iterable of ``(frame number, RGB frame)``, with what is known about the source.

    Attributes:
        name: what to call the sequence (the file or folder stem, or "stream").
        fps: frames per second (the container's, 25 for a folder, the stream's if it tells).
        frame_count: frames in the source when known (0 for a live stream).
        live: frames arrive in real time and may be dropped.
        dropped: frames a live source had to drop so far.
    """

    name: str
    fps: float
    frame_count: int
    live: bool = False
    dropped: int = 0
    _frames: Iterator[np.ndarray] = field(default=iter(()), repr=False)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        yield from enumerate(self._frames, start=1)


#: A live stream silent for this long has ended (OpenCV's FFmpeg would wait 30 s).
STREAM_TIMEOUT_S = 10.0


def open_source(spec: str | Path, stream_timeout_s: float = STREAM_TIMEOUT_S) -> FrameSource:
    """The frame source ``spec`` names (see the module docstring); a live stream that sends nothing
    for ``stream_timeout_s`` (to connect, or between frames) has ended.

    Raises:
        InputError: a missing path, an empty folder, a file or stream that yields no frame.
    """
    text = str(spec)
    if _URL.match(text):
        return _stream(text, stream_timeout_s)
    path = Path(text)
    if path.is_dir():
        return _folder(path)
    if not path.is_file():
        raise InputError(path, "no such video file, frame folder or stream URL")
    return _video(path)


def _video(path: Path) -> FrameSource:
    fps, count, frames = open_video(path)
    return FrameSource(path.stem, fps, count, _frames=frames)


def _folder(path: Path) -> FrameSource:
    files = [p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
    if not files and (path / "img1").is_dir():  # a MOT sequence folder: its images
        return _folder(path / "img1")
    if not files:
        raise InputError(path, f"no frames ({', '.join(IMAGE_SUFFIXES)}) in this folder")
    numbered = [p for p in files if re.search(r"\d+", p.stem)]
    if len(numbered) != len(files):
        raise InputError(path, "frame images must carry their number in the name (000001.jpg, img_12.png, ...)")
    files.sort(key=lambda p: (int(re.findall(r"\d+", p.stem)[-1]), p.name))
    name = path.parent.name if path.name == "img1" else path.name

    def frames() -> Iterator[np.ndarray]:
        for file in files:
            bgr = cv2.imread(str(file), cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError(file, "not a readable image")
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    return FrameSource(name, 25.0, len(files), _frames=frames())


class _LatestFrame:
    """A reader thread that keeps only the newest frame of a live capture."""

    def __init__(self, capture: cv2.VideoCapture, source: FrameSource) -> None:
        self._capture, self._source = capture, source
        self._frame: np.ndarray | None = None
        self._ended = False
        self._ready = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while True:
            ok, frame = self._capture.read()
            with self._ready:
                if not ok:
                    self._ended = True
                    self._ready.notify()
                    return
                if self._frame is not None:
                    self._source.dropped += 1  # the consumer did not take the previous one in time
                self._frame = frame
                self._ready.notify()

    def frames(self) -> Iterator[np.ndarray]:
        try:
            while True:
                with self._ready:
                    while self._frame is None and not self._ended:
                        self._ready.wait()
                    if self._frame is None:
                        return
                    frame, self._frame = self._frame, None
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        finally:
            self._capture.release()


def _stream(url: str, timeout_s: float) -> FrameSource:
    ms = max(1, round(timeout_s * 1000))
    capture = cv2.VideoCapture(url, cv2.CAP_FFMPEG,
                               [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms])
    if not capture.isOpened():
        raise InputError(url, "cannot open the stream (is the address right and the stream up?)")
    source = FrameSource("stream", float(capture.get(cv2.CAP_PROP_FPS) or 25.0), 0, live=True)
    source._frames = _LatestFrame(capture, source).frames()
    return source
