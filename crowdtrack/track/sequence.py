"""The tracker over a whole sequence of detections held in memory: frames in order, empty ones too."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from crowdtrack.track.config import TrackerConfig
from crowdtrack.track.lag import LaggedOutput
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, MotTable, TrackedPoints


def iter_frames(det: MotTable, num_frames: int, altitude_m: np.ndarray | None = None,
                frame_size: tuple[int, int] | None = None) -> Iterator[FrameContext]:
    """Every frame 1 .. num_frames (empty ones too: tracks age in them) as a tracker input."""
    bounds = np.searchsorted(det.frame, np.arange(1, num_frames + 2))
    xy, conf = det.xy, det.conf
    for f in range(1, num_frames + 1):
        lo, hi = bounds[f - 1], bounds[f]
        alt = None if altitude_m is None else float(altitude_m[f - 1])
        yield FrameContext(f, xy[lo:hi], conf[lo:hi], altitude_m=alt, frame_size=frame_size)


def track_sequence(det: MotTable, num_frames: int, config: TrackerConfig, altitude_m: np.ndarray | None = None,
                   sink: Callable[[TrackedPoints], None] | None = None,
                   frame_size: tuple[int, int] | None = None, lag: int = 0) -> list[TrackedPoints]:
    """Track one sequence; every frame's output also goes to ``sink`` as soon as it is settled
    (``lag`` frames late: :class:`crowdtrack.track.lag.LaggedOutput`; 0: at once, the strict
    online output)."""
    lagged = LaggedOutput(Tracker(config), lag)
    out: list[TrackedPoints] = []

    def emit(settled: list[TrackedPoints]) -> None:
        out.extend(settled)
        if sink is not None:
            for points in settled:
                sink(points)

    for ctx in iter_frames(det, num_frames, altitude_m, frame_size):
        emit(lagged.step(ctx)[1])
    emit(lagged.flush())
    return out


def tracks_table(out: list[TrackedPoints]) -> MotTable:
    """The frames' outputs of a tracker as one MOT table (points, ids, shown confidences)."""
    if not out:
        return MotTable.empty()
    frame = np.concatenate([np.full(len(o), o.frame) for o in out])
    return MotTable.from_points(frame, np.concatenate([o.id for o in out]),
                                np.concatenate([o.xy for o in out]).reshape(-1, 2),
                                np.concatenate([o.score for o in out]))
