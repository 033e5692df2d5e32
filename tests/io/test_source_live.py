"""A live source slower to consume than the camera sends: frames numbered as they arrive, skipped
evenly at the consumer's pace, one frame held."""

from __future__ import annotations

import time

import numpy as np

from crowdtrack.io.source import FrameSource, _LatestFrame


class _Camera:
    """A capture that sends ``frames`` frames at ``fps``, each filled with its own number."""

    def __init__(self, frames: int, fps: float) -> None:
        self.frames, self.interval = frames, 1.0 / fps
        self.sent = 0
        self.start = time.monotonic()
        self.released = False
        self.retrieved = 0  # frames converted and copied out (the kept ones)

    def grab(self) -> bool:
        if self.sent >= self.frames:
            return False
        due = self.start + self.sent * self.interval
        time.sleep(max(0.0, due - time.monotonic()))
        self.sent += 1
        return True

    def retrieve(self) -> tuple[bool, np.ndarray]:
        self.retrieved += 1
        return True, np.full((4, 4, 3), self.sent % 256, np.uint8)

    def release(self) -> None:
        self.released = True


def _consume(source: FrameSource, camera: _Camera, busy_s: float) -> list[int]:
    source._numbered = _LatestFrame(camera, source).frames()  # type: ignore[arg-type]
    got = []
    for index, rgb in source:
        assert rgb[0, 0, 0] == index % 256  # the number is the camera's own count
        got.append(index)
        time.sleep(busy_s)
    return got


def test_a_slow_consumer_gets_every_kth_frame_numbered_by_arrival() -> None:
    camera = _Camera(frames=150, fps=100.0)
    source = FrameSource("stream", 100.0, 0, live=True)
    got = _consume(source, camera, busy_s=0.028)  # about 3.5 frame intervals a frame
    steps = np.diff(got)
    assert camera.released
    assert (steps > 0).all()
    assert source.dropped == 150 - len(got)
    # after the pace is learnt, the steps are even: one stride (4 here), with the odd frame of scheduling jitter
    settled = steps[len(steps) // 3:]
    assert np.median(settled) == source.stride >= 3
    assert np.mean(np.abs(settled - np.median(settled)) <= 1) >= 0.8
    assert len(got) >= 150 / (source.stride + 1) - 2
    assert camera.retrieved <= len(got) + 3  # the skipped frames were never copied out


def test_a_fast_consumer_gets_every_frame() -> None:
    camera = _Camera(frames=60, fps=100.0)
    source = FrameSource("stream", 100.0, 0, live=True)
    got = _consume(source, camera, busy_s=0.0)
    assert got == list(range(1, 61)) and source.dropped == 0 and source.stride == 1
    assert source.behind_s[1] < 0.05  # read as fast as the camera sent


def test_a_reader_slower_than_the_camera_is_seen_to_fall_behind() -> None:
    class _SlowDecoder(_Camera):
        def grab(self) -> bool:  # the camera sends 100 fps, but each frame takes 20 ms to decode
            time.sleep(0.02)
            return super().grab()

    camera = _SlowDecoder(frames=40, fps=100.0)
    source = FrameSource("stream", 100.0, 0, live=True)
    _consume(source, camera, busy_s=0.0)
    # 40 frames read in about 0.8 s that the camera sent in 0.4 s
    assert 0.25 < source.behind_s[0] <= source.behind_s[1] < 1.5


def test_a_silence_of_the_camera_is_not_counted_as_falling_behind() -> None:
    class _Pausing(_Camera):
        def grab(self) -> bool:  # 1.2 s of silence after frame 20 (a stalled link, or the stream's end)
            if self.sent == 20:
                time.sleep(1.2)
                self.start += 1.2
            return super().grab()

    source = FrameSource("stream", 100.0, 0, live=True)
    assert len(_consume(source, _Pausing(frames=40, fps=100.0), busy_s=0.0)) == 40
    assert source.behind_s[1] < 0.1
