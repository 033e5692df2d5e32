"""The online system, video to trajectories: decode, localise, compensate camera motion, track.

``run(source, out_dir, settings, localiser)`` takes frames from a ``FrameSource`` (video file, frame folder
or live stream) and, per frame: the localiser gives points and its 16-channel feature map; CMC
estimates the camera's motion from the image (corners away from the detections); the tracker
steps with the altitude-aware gate, the crop classifier and the correlation filters on those
features, each switchable (``Settings``). It writes as it goes:

* ``tracks.txt``: MOT rows of the confirmed tracks (20 x 20 boxes; visibility 1 matched, 0 shown
  coasting), flushed every frame, so an interrupted run keeps every frame it finished;
* ``summary.json``: unique count, count per frame, settings, frames per second and milliseconds
  per frame of each stage, dropped frames of a live source; rewritten every ``summary_every``
  frames and at the end;
* with ``video``: ``tracks.mp4``, the frames with each confirmed person's point and trail.

Memory stays flat over a long video: only the tracker's state, the previous frame's features, the
trails of the last ``TRAIL_FRAMES`` frames and one count per frame are kept (``benchmarks/long_run.py``:
+12 MB over 18,000 frames after warm-up).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.io.outputs import write_json
from crowdtrack.io.source import FrameSource
from crowdtrack.io.track_file import TrackFileWriter
from crowdtrack.localise.infer import Localiser
from crowdtrack.track.classify import CropClassifier
from crowdtrack.track.cmc import CameraMotionEstimator, CmcConfig
from crowdtrack.track.config import TrackerConfig, preset
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, TrackedPoints
from crowdtrack.viz.annotate import TRAIL_FRAMES, annotate


@dataclass(frozen=True, slots=True)
class Settings:
    """What the online system runs.

    Attributes:
        tracker: the tracker's configuration (``classify`` and ``ddcf`` switch CLS and DDCF).
        cmc: estimate and compensate the camera's motion.
        cmc_config: its settings.
        altitude_m: altitude of every frame when there is no telemetry (None: unknown, the gate
            stays at its base).
        video: also write the annotated video.
        summary_every: rewrite ``summary.json`` every this many frames.
    """

    tracker: TrackerConfig = field(default_factory=lambda: preset("crowdtrack").with_modules(cls=True, ddcf=True))
    cmc: bool = True
    cmc_config: CmcConfig = field(default_factory=CmcConfig)
    altitude_m: float | None = None
    video: bool = False
    summary_every: int = 100

    def __post_init__(self) -> None:
        if self.altitude_m is not None and not self.altitude_m > 0:
            raise ConfigError("altitude", f"must be a positive number of metres, got {self.altitude_m}")
        if self.summary_every < 1:
            raise ConfigError("summary_every", f"must be >= 1, got {self.summary_every}")


STAGES = ("decode", "localise", "cmc", "track", "write")


def altitude_at(altitudes: np.ndarray | None, index: int, default: float | None = None) -> float | None:
    """Frame ``index``'s altitude from per-frame telemetry (index 0 for frame 1; frames beyond it keep
    the last value), or ``default`` without telemetry."""
    if altitudes is None:
        return default
    return float(altitudes[min(index, len(altitudes)) - 1])


class _Online:
    """One run's state: the tracker, CMC, the stage clocks, the counts and the annotated video."""

    def __init__(self, source: FrameSource, out_dir: Path, settings: Settings, localiser: Localiser,
                 classifier: CropClassifier | None, altitudes: np.ndarray | None) -> None:
        self.source, self.out_dir, self.settings = source, out_dir, settings
        self.localiser, self.classifier, self.altitudes = localiser, classifier, altitudes
        self.tracker = Tracker(settings.tracker, classifier=classifier)
        self.cmc = CameraMotionEstimator(settings.cmc_config) if settings.cmc else None
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.counts: list[int] = []
        self.cmc_failures = 0
        self.writer: object | None = None
        self.trails: deque[TrackedPoints] = deque(maxlen=TRAIL_FRAMES)
        self.started = time.perf_counter()
        self.finished = False
        self.frame_size: list[int] | None = None  # [width, height], for geo-referencing the tracks later

    def frame(self, index: int, rgb: np.ndarray) -> TrackedPoints:
        """Localise, compensate and track one frame; returns what is shown in it."""
        t0 = time.perf_counter()
        self.frame_size = self.frame_size or [int(rgb.shape[1]), int(rgb.shape[0])]
        found, features = self.localiser(np.ascontiguousarray(rgb[..., ::-1]))
        t1 = time.perf_counter()
        warp = None
        if self.cmc is not None:
            motion = self.cmc.update(rgb, exclude=found[:, :2])
            warp = motion.warp if motion.ok else None
            self.cmc_failures += index > 1 and not motion.ok
        t2 = time.perf_counter()
        altitude = altitude_at(self.altitudes, index, self.settings.altitude_m)
        shown = self.tracker.step(FrameContext.from_localiser(index, rgb, found, features, altitude, warp))
        t3 = time.perf_counter()
        self.seconds["localise"] += t1 - t0
        self.seconds["cmc"] += t2 - t1
        self.seconds["track"] += t3 - t2
        self.counts.append(len(shown))
        return shown

    def draw(self, rgb: np.ndarray, shown: TrackedPoints) -> None:
        """Append the frame, annotated, to ``tracks.mp4``."""
        h, w = rgb.shape[0] // 2 * 2, rgb.shape[1] // 2 * 2  # H.264 wants even sizes
        if self.writer is None:
            from crowdtrack.io.video import VideoWriter

            self.writer = VideoWriter(self.out_dir / "tracks.mp4", w, h, self.source.fps)
        self.trails.append(shown)
        self.writer.write(annotate(rgb[:h, :w], self.trails))  # type: ignore[attr-defined]

    def summary(self, done: bool) -> dict[str, object]:
        frames = len(self.counts)
        wall = time.perf_counter() - self.started
        settings = self.settings
        return {
            "source": self.source.name, "frames": frames, "finished": done, "source_fps": self.source.fps,
            "frame_size": self.frame_size,
            "unique_count": int(self.tracker.next_id - 1), "count_per_frame": self.counts,
            "fps": frames / wall if wall > 0 else 0.0,
            "ms_per_frame": {k: 1e3 * v / max(frames, 1) for k, v in self.seconds.items()},
            "dropped_frames": self.source.dropped, "cmc_failures": self.cmc_failures,
            "settings": {"tracker": asdict(settings.tracker), "cmc": settings.cmc,
                         "cmc_config": asdict(settings.cmc_config), "altitude_m": settings.altitude_m,
                         "telemetry": self.altitudes is not None,
                         "classifier": self.classifier.source if self.classifier is not None else None},
        }


def run(source: FrameSource, out_dir: Path, settings: Settings, localiser: Localiser,
        classifier: CropClassifier | None = None, altitudes: np.ndarray | None = None,
        progress: Callable[[int, float], None] | None = None) -> dict[str, object]:
    """Track the people of ``source`` into ``out_dir``; return the summary (also in ``summary.json``).

    Args:
        altitudes: per-frame altitude (telemetry), index 0 for frame 1; frames beyond it keep the
            last value.
        progress: called after every frame with its number and the frames per second so far.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    online = _Online(source, out_dir, settings, localiser, classifier, altitudes)
    frames = iter(source)
    try:
        _loop(online, frames, progress)
    finally:  # an interrupted run still leaves a playable video and a summary of what it did
        if online.writer is not None:
            online.writer.close()  # type: ignore[attr-defined]
        result = online.summary(online.finished)
        write_json(out_dir / "summary.json", result)
    return result


def _loop(online: _Online, frames: Iterator[tuple[int, np.ndarray]], progress: Callable[[int, float], None] | None
          ) -> None:
    settings, out_dir = online.settings, online.out_dir
    with TrackFileWriter(out_dir / "tracks.txt") as tracks_file:
        while True:
            t0 = time.perf_counter()
            item = next(frames, None)
            online.seconds["decode"] += time.perf_counter() - t0
            if item is None:
                break
            index, rgb = item
            shown = online.frame(index, rgb)
            t1 = time.perf_counter()
            tracks_file.write(shown)
            if settings.video:
                online.draw(rgb, shown)
            online.seconds["write"] += time.perf_counter() - t1
            if index % settings.summary_every == 0:
                write_json(out_dir / "summary.json", online.summary(False))
            if progress is not None:
                progress(index, index / (time.perf_counter() - online.started))
    online.finished = True
