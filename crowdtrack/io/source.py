"""Where frames come from: a video file, a folder of numbered images, or a live stream.

``open_source(spec)`` picks by the spec: a URL (``rtsp://``, ``rtmp://``, ``udp://``, ``http(s)://``,
``srt://``: a drone's ground station relaying its feed) is read live; an existing folder is read as
its images in frame order (DroneCrowd ships sequences as numbered JPEGs); anything else must be a
video file OpenCV's FFmpeg decodes (MP4, MOV, AVI, MKV; H.264 and the H.265 of DJI footage).

Frames are RGB uint8, numbered from 1. A live source never falls behind and never queues: a
reader thread numbers every frame as it arrives (so a frame's number is its time in the flight,
whatever was skipped) and keeps one. When the consumer is slower than the camera it skips frames
evenly: it keeps every ``stride``-th frame, the stride following the consumer's measured pace
(``ceil(seconds per frame taken x camera fps)``), so the tracker steps at a steady rate its motion
model and the camera motion estimate can follow, rather than at whatever frame happened to be
newest. A kept frame the consumer has still not taken when the next is kept is replaced (the
newest wins). Frames not taken are counted in ``dropped``; memory holds one frame.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io._native import NativeStderr
from crowdtrack.io.images import image_size
from crowdtrack.io.video import DecodeReport, open_video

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
        report: for a video file, what decoding it found (frames decoded of those listed, damaged
            data), complete once the frames are exhausted.
        first: the number of the first frame the source yields (1, or later for a resumed run).
        size: (width, height) of the frames when known before they are read (a file, a folder).
        stride: a live source's current skip: every ``stride``-th frame is kept (1: none skipped).
        behind_s: how far a live source's reading has fallen behind the camera's clock, s: the time
            since its first frame less the frames read over ``fps`` (what skipping after decoding
            cannot recover: the decoder itself is too slow), now and at most so far.
    """

    name: str
    fps: float
    frame_count: int
    live: bool = False
    dropped: int = 0
    report: DecodeReport | None = None
    first: int = 1
    size: tuple[int, int] | None = None
    stride: int = 1
    behind_s: list[float] = field(default_factory=lambda: [0.0, 0.0])
    _frames: Iterator[np.ndarray] = field(default=iter(()), repr=False)
    _numbered: Iterator[tuple[int, np.ndarray]] | None = field(default=None, repr=False)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        if self._numbered is not None:  # a live source numbers its frames as they arrive
            yield from self._numbered
            return
        yield from enumerate(self._frames, start=self.first)

    def close(self) -> None:
        """Release the file or stream before the frames are exhausted."""
        close = getattr(self._numbered if self._numbered is not None else self._frames, "close", None)
        if close is not None:
            close()

    def problem(self) -> str | None:
        """What the user should be told about the source after reading it (a truncated or damaged video)."""
        return self.report.problem() if self.report is not None else None


#: A live stream silent for this long has ended (OpenCV's FFmpeg would wait 30 s).
STREAM_TIMEOUT_S = 10.0


def open_source(spec: str | Path, stream_timeout_s: float = STREAM_TIMEOUT_S, start: int = 1) -> FrameSource:
    """The frame source ``spec`` names (see the module docstring); a live stream that sends nothing
    for ``stream_timeout_s`` (to connect, or between frames) has ended. With ``start`` the frames
    before it are skipped (a resumed run; not for a live stream).

    Raises:
        InputError: a missing path, an empty folder, a file or stream that yields no frame.
    """
    text = str(spec)
    if _URL.match(text):
        if start != 1:
            raise InputError(text, "a live stream cannot be resumed")
        return _stream(text, stream_timeout_s)
    path = Path(text)
    if path.is_dir():
        return _folder(path, start)
    if not path.exists():
        raise InputError(path, "no such video file, frame folder or stream URL")
    return _video(path, start)


def is_stream(spec: str | Path) -> bool:
    """Whether ``spec`` names a live stream (a URL) rather than a file or folder."""
    return bool(_URL.match(str(spec)))


def _video(path: Path, start: int = 1) -> FrameSource:
    video = open_video(path, start)
    return FrameSource(path.stem, video.fps, video.frame_count, report=video.report, first=start, size=video.size,
                       _frames=video.frames)


def _folder(path: Path, start: int = 1) -> FrameSource:
    """A folder of numbered images; every image's format and size is checked before the first is read
    (from its header: a folder of ten thousand frames is checked in about a second), so that a bad
    frame in the middle does not end a long run."""
    files = [p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
    if not files and (path / "img1").is_dir():  # a MOT sequence folder: its images
        return _folder(path / "img1", start)
    if not files:
        raise InputError(path, f"no frames ({', '.join(IMAGE_SUFFIXES)}) in this folder")
    files = _in_frame_order(path, files)
    name = path.parent.name if path.name == "img1" else path.name
    size = _same_size(files)

    def frames() -> Iterator[np.ndarray]:
        shape = None
        for file in files[start - 1:]:
            rgb = read_image(file)
            shape = shape or rgb.shape[:2]
            if rgb.shape[:2] != shape:  # the headers agreed, but a rotation tag turned this one
                raise InputError(file, f"is {rgb.shape[1]} x {rgb.shape[0]} px as decoded, the frames before it "
                                       f"{shape[1]} x {shape[0]}: every frame of a folder must have the same size")
            yield rgb

    return FrameSource(name, 25.0, len(files), first=start, size=size, _frames=frames())


def _in_frame_order(folder: Path, files: list[Path]) -> list[Path]:
    """The images of a folder sorted by the number in their names (the last run of digits), which must
    run without a gap or a repeat from 1 (or from 0, as some extraction scripts write them).

    A frame's number in the run is its place in this order; a missing or doubled image would shift
    every frame after it against the ground truth and the telemetry, which are numbered by the
    names, so such a folder is refused rather than renumbered.

    Raises:
        InputError: naming the folder and the first name without a number, the first missing number
            or the first number two images carry.
    """
    numbers: dict[int, Path] = {}
    for file in sorted(files, key=lambda p: p.name):
        digits = re.findall(r"[0-9]+", file.stem)
        if not digits:
            raise InputError(folder, f"{file.name}: frame images must carry their number in the name "
                                     "(000001.jpg, img_12.png, ...)")
        number = int(digits[-1])
        if number in numbers:
            raise InputError(folder, f"frame number {number} appears twice ({numbers[number].name} and {file.name}): "
                                     "every frame must have one image")
        numbers[number] = file
    first = min(numbers)
    if first > 1:
        raise InputError(folder, f"the frames start at number {first} ({numbers[first].name}): frames 1 to {first - 1} "
                                 "are missing (frames are numbered from 1)")
    missing = next((n for n in range(first, first + len(numbers)) if n not in numbers), None)
    if missing is not None:
        raise InputError(folder, f"frame number {missing} is missing (the images run from {first} to {max(numbers)}): "
                                 "every frame must have its image, or the frames after the gap are misnumbered")
    return [numbers[n] for n in sorted(numbers)]


def _same_size(files: list[Path]) -> tuple[int, int]:
    """The (width, height) every image in ``files`` has, read from their headers (decoding the few whose
    format has no header reader here).

    Raises:
        InputError: an image that is not one, or whose size differs from the first's.
    """
    size: tuple[int, int] | None = None
    for file in files:
        here = image_size(file)
        if here is None:
            rgb = read_image(file)
            here = (rgb.shape[1], rgb.shape[0])
        if size is None:
            size = here
        elif here != size:
            raise InputError(file, f"is {here[0]} x {here[1]} px, but {files[0].name} is {size[0]} x {size[1]}: every "
                                   "frame of a folder must have the same size")
    assert size is not None
    return size


def read_image(path: Path) -> np.ndarray:
    """An image file as RGB uint8, the decoder's own messages kept off the terminal.

    Raises:
        InputError: the file is not an image OpenCV can decode.
    """
    native = NativeStderr()
    try:
        with native:
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    finally:
        native.close()
    if bgr is None:
        said = f" ({native.first_message})" if native.first_message else ""
        raise InputError(path, f"not a readable image{said}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class _LatestFrame:
    """A reader thread that numbers a live capture's frames as they arrive and keeps one of every
    ``stride`` (see the module docstring)."""

    def __init__(self, capture: cv2.VideoCapture, source: FrameSource) -> None:
        self._capture, self._source = capture, source
        self._frame: tuple[int, np.ndarray] | None = None
        self._ended = False
        self._arrived = 0  # frames the camera has sent
        self._kept = 0  # number of the last frame kept
        self._pace_s: float | None = None  # seconds between the consumer's takes (running mean)
        self._first_s, self._first_index = 0.0, 1  # when the clock started, and at which frame
        self._last_s = 0.0  # when the last frame was read
        self._ready = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while True:
            # every frame is decoded (a stream's frames build on each other), but only a kept one is
            # converted and copied out (retrieve)
            ok = self._capture.grab()
            with self._ready:
                if not ok:
                    self._ended = True
                    self._ready.notify()
                    return
                self._arrived += 1
                self._clock(time.monotonic())
                if self._kept and self._arrived - self._kept < self._source.stride:
                    self._source.dropped += 1  # skipped: not this frame's turn
                    continue
            ok, frame = self._capture.retrieve()
            with self._ready:
                if not ok:  # a frame that decoded to nothing: skipped like the others
                    self._source.dropped += 1
                    continue
                if self._frame is not None:
                    self._source.dropped += 1  # kept but not taken in time: the newer one wins
                self._kept = self._arrived
                self._frame = (self._arrived, frame)
                self._ready.notify()

    def _clock(self, now: float) -> None:
        """How far the reading is behind the camera (see ``FrameSource.behind_s``). A silence of
        :data:`SILENCE_S` or more between two frames is the camera's (a stalled link, or the last
        frame, which FFmpeg hands over only when the stream has timed out), not the reader's: the
        clock starts again after it."""
        if self._arrived == 1 or now - self._last_s >= SILENCE_S:
            self._first_s, self._first_index = now, self._arrived
        self._last_s = now
        behind = max(0.0, (now - self._first_s) - (self._arrived - self._first_index) / self._source.fps)
        self._source.behind_s = [behind, max(behind, self._source.behind_s[1])]

    def _follow_pace(self, busy_s: float) -> None:
        """Set the stride from the consumer's pace: the seconds it spent away between two takes (time it
        then waited for the camera is not its own)."""
        rate = _PACE_RATE if self._pace_s is not None else 1.0
        self._pace_s = busy_s if self._pace_s is None else self._pace_s + rate * (busy_s - self._pace_s)
        stride = math.ceil(self._pace_s * self._source.fps * _PACE_MARGIN)
        self._source.stride = max(1, min(stride, MAX_STRIDE))

    def frames(self) -> Iterator[tuple[int, np.ndarray]]:
        try:
            returned: float | None = None  # when the consumer got the last frame
            while True:
                asked = time.monotonic()
                with self._ready:
                    while self._frame is None and not self._ended:
                        self._ready.wait()
                    if self._frame is None:
                        return
                    (index, frame), self._frame = self._frame, None
                now = time.monotonic()
                if returned is not None:
                    self._follow_pace(asked - returned)
                returned = now
                yield index, cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        finally:
            self._capture.release()


#: A gap between two frames this long is a silence of the camera's, not a slow reader, s.
SILENCE_S = 1.0
#: A live source keeps at most one frame in this many (a consumer slower than that loses the stream).
MAX_STRIDE = 250
#: How fast the stride follows the consumer's pace (share of each new take), and the margin that keeps
#: the stride from sitting exactly at the consumer's limit, where every other frame would be late.
_PACE_RATE, _PACE_MARGIN = 0.2, 1.05


def check_stream_address(url: str) -> None:
    """Refuse a stream URL whose port or host cannot be right, before FFmpeg waits its timeout on it.

    >>> check_stream_address("udp://127.0.0.1:5600")
    >>> check_stream_address("udp://127.0.0.1:99999")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: udp://127.0.0.1:99999: port 99999 is not in 1 to 65535
    """
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:  # not a number, or out of range
        raw = parts.netloc.rpartition(":")[2]
        raise InputError(url, f"port {raw} is not in 1 to 65535" if raw.isdigit() else
                              f"port {raw!r} is not a number") from None
    if port == 0:
        raise InputError(url, "port 0 is not in 1 to 65535")
    if parts.scheme.lower() not in ("udp", "srt") and not parts.hostname:
        raise InputError(url, "no host in the address (scheme://host[:port]/...)")


def _stream(url: str, timeout_s: float) -> FrameSource:
    check_stream_address(url)
    ms = max(1, round(timeout_s * 1000))
    native = NativeStderr()  # only around opening: later reads run on the reader thread
    try:
        with native:
            capture = cv2.VideoCapture(url, cv2.CAP_FFMPEG,
                                       [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms])
            opened = capture.isOpened()
    finally:
        native.close()
    if not opened:
        said = f" ({native.first_message})" if native.first_message else ""
        raise InputError(url, f"cannot open the stream{said} (is the address right and the stream up?)")
    fps = capture.get(cv2.CAP_PROP_FPS)
    source = FrameSource("stream", float(fps) if 0 < fps <= 10_000 else 25.0, 0, live=True)
    source._numbered = _LatestFrame(capture, source).frames()
    return source
