"""Counting lines and zones frame by frame, for the live monitor.

:mod:`crowdtrack.geo.lines` counts a whole flight at once; a live page needs the same numbers as
each frame comes: a zone's occupancy and density now, a line's crossings so far and its flow over
the last minute. The rules are those of :func:`crowdtrack.geo.lines.count_lines` (a side holds after
``min_frames`` points on it, a crossing is a change between held sides whose entering step meets
the drawn segment within ``max_gap`` frames; "in" is the left of A->B), kept per track as state
instead of being found in sorted arrays, so each frame costs in proportion to the people in view.

The live numbers are those of the tracks as shown at each frame; the report after the flight,
made from the settled ``tracks.txt``, is the record.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from crowdtrack.geo.lines import LineConfig, points_in_polygon, polygon_area_m2

#: Flow per minute is counted over this much video time (less at the start of a flight).
FLOW_WINDOW_S = 60.0


@dataclass(slots=True)
class _Side:
    """One track's sides of one line: the held side, the current run, and the step that began it."""

    held: bool | None = None
    run_side: bool = False
    run_length: int = 0
    run_step: tuple[np.ndarray, np.ndarray, int, int] | None = None  # (before, first, frame before, frame first)
    last: tuple[np.ndarray, int] | None = None


@dataclass(slots=True)
class LiveLine:
    """Crossings of one line so far (``in_total``, ``out_total``) and their times, for the flow."""

    name: str
    a: np.ndarray
    b: np.ndarray
    config: LineConfig = field(default_factory=LineConfig)
    in_total: int = 0
    out_total: int = 0
    _tracks: dict[int, _Side] = field(default_factory=dict)
    _times: deque[float] = field(default_factory=deque)

    def update(self, frame: int, time_s: float, ids: np.ndarray, east_north: np.ndarray) -> int:
        """Take one frame's tracks (ids (K,), positions (K, 2) m; NaN rows skipped); returns the new
        crossings."""
        d = self.b - self.a
        new = 0
        for tid, p in zip(ids.tolist(), east_north, strict=True):
            if not np.isfinite(p).all():
                continue
            cross = d[0] * (p[1] - self.a[1]) - d[1] * (p[0] - self.a[0])
            went_in = self._step(self._tracks.setdefault(tid, _Side()), p, frame, bool(cross >= 0))
            if went_in is not None:
                new += 1
                self.in_total += went_in
                self.out_total += not went_in
                self._times.append(time_s)
        while self._times and self._times[0] <= time_s - FLOW_WINDOW_S:
            self._times.popleft()
        return new

    def _step(self, side: _Side, p: np.ndarray, frame: int, left: bool) -> bool | None:
        """Advance one track; True/False for a counted crossing "in"/"out", None otherwise."""
        if side.last is None or left != side.run_side:
            before = side.last
            side.run_side, side.run_length = left, 0
            side.run_step = (before[0], p, before[1], frame) if before is not None else None
        side.run_length += 1
        side.last = (p, frame)
        if side.run_length != self.config.min_frames:
            return None
        was, side.held = side.held, left
        if was is None or was == left or side.run_step is None:
            return None
        i, j, fi, fj = side.run_step
        if fj - fi > self.config.max_gap or not self._meets(i, j):
            return None
        return left

    def _meets(self, i: np.ndarray, j: np.ndarray) -> bool:
        """Whether the step i -> j (on opposite sides of the line) meets the segment itself."""
        d = self.b - self.a
        ci = d[0] * (i[1] - self.a[1]) - d[1] * (i[0] - self.a[0])
        cj = d[0] * (j[1] - self.a[1]) - d[1] * (j[0] - self.a[0])
        if ci == cj:
            return False
        q = i + ci / (ci - cj) * (j - i)
        u = float((q - self.a) @ d / (d @ d))
        return 0.0 <= u <= 1.0

    def flow_per_min(self, time_s: float) -> float:
        """Crossings (both ways) per minute over the last :data:`FLOW_WINDOW_S` s of video (or the
        time so far, at least 10 s, at the start)."""
        span = min(FLOW_WINDOW_S, max(time_s, 10.0))
        return len(self._times) * 60.0 / span

    def forget(self, alive: set[int]) -> None:
        """Drop the state of tracks no longer shown (their next point would start afresh anyway)."""
        for tid in [t for t in self._tracks if t not in alive]:
            del self._tracks[tid]


@dataclass(frozen=True, slots=True, eq=False)
class LiveZone:
    """One zone in ENU metres, with its area."""

    name: str
    polygon_m: np.ndarray

    @property
    def area_m2(self) -> float:
        """The polygon's area, m²."""
        return polygon_area_m2(self.polygon_m)

    def occupancy(self, east_north: np.ndarray) -> int:
        """People inside now (NaN positions are outside)."""
        return int(points_in_polygon(east_north, self.polygon_m).sum()) if len(east_north) else 0
