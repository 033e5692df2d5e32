"""The paper's point-oriented SORT tracker, vectorised over tracks.

``Tracker(config).step(frame)`` per frame, online. All tracks live in parallel arrays (state,
covariance, counters); a frame is one batched Kalman predict, a sweep-line gate, the component-wise
assignment of ``assign.py``, one batched update, and array bookkeeping. See ``config.py`` for the
decisions where the paper's text and the authors' code differ.

Ids: a track gets its id when it is confirmed, so ids are 1, 2, ... without gaps and the largest id
is the number of people counted so far (unconfirmed tracks never consume one).
"""

from __future__ import annotations

import numpy as np

from crowdtrack.track import kalman
from crowdtrack.track.assign import best_matching, gated_pairs
from crowdtrack.track.config import TrackerConfig
from crowdtrack.types import FrameContext, TrackedPoints


class Tracker:
    """Online multi-point tracker.

    >>> t = Tracker(TrackerConfig(min_hits=2))
    >>> [len(t.step(FrameContext.of(f, [[10.0 + f, 20.0]]))) for f in (1, 2, 3)]
    [0, 1, 1]
    """

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids start again at 1)."""
        self.mean = np.zeros((0, 4))
        self.predicted = np.zeros((0, 2))
        self.cov = np.zeros((0, 3))  # per-axis covariance (pp, pv, vv), see kalman.py
        self.out_id = np.zeros(0, np.int64)  # 0 while tentative
        self.hits = np.zeros(0, np.int64)
        self.streak = np.zeros(0, np.int64)
        self.misses = np.zeros(0, np.int64)
        self.score = np.zeros(0)
        self.next_id = 1
        self.innovation_std = self.config.kalman.measurement_std
        self.seen_detections = False
        self.last_index: int | None = None

    @property
    def confirmed(self) -> np.ndarray:
        """(T,) bool: tracks that have an id."""
        return self.out_id > 0

    def step(self, frame: FrameContext) -> TrackedPoints:
        """Advance by one frame and return the confirmed tracks to show in it.

        Raises:
            ValueError: when frames do not come in increasing order.
        """
        if self.last_index is not None and frame.index <= self.last_index:
            raise ValueError(f"frame {frame.index} after frame {self.last_index}: frames must increase")
        self.last_index = frame.index
        cfg = self.config
        if frame.warp is not None and len(self.mean):
            self.mean, self.cov = kalman.warp(self.mean, self.cov, frame.warp)
        if len(self.mean):
            self.mean, self.cov = kalman.predict(self.mean, self.cov, cfg.kalman)
        self.predicted = self.mean[:, :2].copy()  # kept aligned with the tracks through deletions and births
        track_det = self._associate(frame, self.predicted)
        self._update(frame, track_det)
        self._confirm()
        self._delete()
        self._birth(frame, track_det)
        self.seen_detections = self.seen_detections or len(frame.points) > 0
        return self._output(frame)

    def gate_radius(self, altitude_m: float | None) -> np.ndarray:
        """(T,) gate radius of every track, px."""
        cfg = self.config
        base = cfg.gate_px
        if cfg.altitude_gating and altitude_m is not None:
            base = max(cfg.gate_px, cfg.gate_px * cfg.altitude_ref_m / altitude_m)  # the paper's ALT
        if cfg.adaptive_gate_sigmas > 0:  # never tighter than the measured detection noise allows
            base = max(base, cfg.adaptive_gate_sigmas * self.innovation_std)
        if cfg.coast_gate_growth_px == 0:
            return np.full(len(self.mean), base)
        grown = base + cfg.coast_gate_growth_px * self.misses
        return np.minimum(grown, max(base, cfg.max_gate_px * base / cfg.gate_px))

    def _associate(self, frame: FrameContext, predicted: np.ndarray) -> np.ndarray:
        """(T,) index of the detection each track takes, or -1.

        One gate search for all detections; with ``low_score`` the pairs of confident detections
        are matched first, then those of weak detections with the confirmed tracks still free.
        """
        cfg = self.config
        track_det = np.full(len(predicted), -1)
        if len(predicted) == 0 or len(frame.points) == 0:
            return track_det
        radius = self.gate_radius(frame.altitude_m)
        t, d, dist = gated_pairs(predicted, radius, frame.points)
        gain = radius.take(t) - dist
        track_x, det_x = predicted[:, 0], frame.points[:, 0]
        if cfg.low_score > 0:
            strong = frame.scores.take(d) >= cfg.low_score
            passes = [strong.nonzero()[0], None]
        else:
            passes = [np.arange(len(t))]
        for k, pairs in enumerate(passes):
            if k == 1:  # weak detections: only for confirmed tracks the first pass left free
                pairs = (~strong & (track_det.take(t) < 0) & (self.out_id.take(t) > 0)).nonzero()[0]
            if len(pairs):
                chosen = pairs.take(best_matching(t.take(pairs), d.take(pairs), gain.take(pairs), track_x, det_x))
                track_det[t.take(chosen)] = d.take(chosen)
        return track_det

    def _update(self, frame: FrameContext, track_det: np.ndarray) -> None:
        matched = np.flatnonzero(track_det >= 0)
        if len(matched):
            det = track_det.take(matched)
            mean, cov = kalman.update(self.mean.take(matched, axis=0), self.cov.take(matched, axis=0),
                                      frame.points.take(det, axis=0), self.config.kalman)
            self._track_innovation(frame.points.take(det, axis=0) - self.predicted.take(matched, axis=0))
            self.mean[matched], self.cov[matched] = mean, cov
            self.score[matched] = frame.scores.take(det)
        hit = track_det >= 0
        self.hits += hit
        self.streak = np.where(hit, self.streak + 1, 0)
        self.misses = np.where(hit, 0, self.misses + 1)

    def _track_innovation(self, innovation: np.ndarray) -> None:
        """Running robust estimate of the per-axis gap between predictions and their detections, px.

        The median absolute innovation of the frame (1.4826 x MAD for a Gaussian), smoothed over
        about 20 frames; it measures detector jitter plus motion the filter does not foresee.
        """
        if self.config.adaptive_gate_sigmas > 0 and len(innovation) >= 10:
            gaps = np.abs(innovation).ravel()
            frame_std = 1.4826 * float(np.partition(gaps, len(gaps) // 2)[len(gaps) // 2])  # the (upper) median
            self.innovation_std += 0.05 * (frame_std - self.innovation_std)

    def _confirm(self) -> None:
        count = self.streak if self.config.consecutive_hits else self.hits
        new = np.flatnonzero((self.out_id == 0) & (count >= self.config.min_hits))
        self.out_id[new] = self.next_id + np.arange(len(new))
        self.next_id += len(new)

    def _delete(self) -> None:
        cfg = self.config
        limit = np.where(self.confirmed, cfg.max_age, cfg.tentative_max_age)
        keep = self.misses <= limit
        if not keep.all():
            self._keep(keep)

    def _keep(self, keep: np.ndarray) -> None:
        self.mean, self.cov = self.mean.compress(keep, axis=0), self.cov.compress(keep, axis=0)
        self.predicted = self.predicted.compress(keep, axis=0)
        self.out_id, self.hits = self.out_id.compress(keep), self.hits.compress(keep)
        self.streak, self.misses, self.score = self.streak.compress(keep), self.misses.compress(keep), \
            self.score.compress(keep)

    def _birth(self, frame: FrameContext, track_det: np.ndarray) -> None:
        """New tracks at the confident detections no track took."""
        cfg = self.config
        free = np.ones(len(frame.points), dtype=bool)
        free[track_det[track_det >= 0]] = False
        free &= frame.scores >= cfg.low_score
        new = np.flatnonzero(free)
        if len(new) == 0:
            return
        mean, cov = kalman.initiate(frame.points.take(new, axis=0), cfg.kalman)
        n = len(new)
        out_id = np.zeros(n, np.int64)
        if cfg.confirm_first_frame and not self.seen_detections:
            out_id = self.next_id + np.arange(n)
            self.next_id += n
        self.mean, self.cov = np.concatenate([self.mean, mean]), np.concatenate([self.cov, cov])
        self.predicted = np.concatenate([self.predicted, mean[:, :2]])
        self.out_id = np.concatenate([self.out_id, out_id])
        self.hits = np.concatenate([self.hits, np.ones(n, np.int64)])
        self.streak = np.concatenate([self.streak, np.ones(n, np.int64)])
        self.misses = np.concatenate([self.misses, np.zeros(n, np.int64)])
        self.score = np.concatenate([self.score, frame.scores.take(new)])
        self._confirm()  # min_hits = 1 confirms at birth

    def _output(self, frame: FrameContext) -> TrackedPoints:
        shown = np.flatnonzero(self.confirmed & (self.misses <= self.config.output_coasting))
        xy = self.mean[:, :2].take(shown, axis=0)
        if self.config.output_prediction:  # tracks born in this frame are at their detection
            xy = self.predicted.take(shown, axis=0)
        order = np.argsort(self.out_id.take(shown))
        shown = shown.take(order)
        return TrackedPoints(frame=frame.index, id=self.out_id.take(shown), xy=xy.take(order, axis=0),
                             score=self.score.take(shown), coasting=self.misses.take(shown) > 0)
