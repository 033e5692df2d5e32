"""The paper's point-oriented SORT tracker, vectorised over tracks.

``Tracker(config).step(frame)`` per frame, online. All tracks live in two arrays, one row per
track (floats: Kalman state and covariance, prediction, score; integers: id and counters), so a
frame is one batched Kalman predict, a gate search, the component-wise assignment of
``assign.py``, one batched update, and a few array operations of bookkeeping whatever the number
of people: at crowd sizes numpy's cost per call, not per element, is what a frame costs, so the
step keeps the calls few. See ``config.py`` for the decisions where the paper's text and the
authors' code differ.

With ``TrackerConfig.classify`` (the paper's CLS) the tracker holds a ``CropClassifier`` and the
frames carry their images: the last matches of a tentative track before it is due are classified
(``_classify``, one batch per frame) and ``_confirm`` drops those whose mean probability is not
above ``classify_min_prob``. With ``TrackerConfig.ddcf`` (the paper's DDCF) the frames carry the
localiser's feature maps, and the confirmed tracks that association leaves without a detection
are carried by the correlation filters (``_carry``, ``dcf.carry``) before the update.

Ids: a track gets its id when it is confirmed, so ids are 1, 2, ... without gaps and the largest id
is the number of people counted so far (unconfirmed tracks never consume one).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.track import kalman
from crowdtrack.track.assign import best_matching, gated_pairs
from crowdtrack.track.classify import CropClassifier, object_radius
from crowdtrack.track.config import TrackerConfig
from crowdtrack.track.dcf import FilterBank, carry
from crowdtrack.types import FrameContext, TrackedPoints, TrackRows

# Columns of the float state: Kalman mean (px, py, vx, vy), per-axis covariance (pp, pv, vv, see
# kalman.py), this frame's prediction (x, y), score of the last matched detection, position at
# the last match, the detection that started the track, the sum of its matched detections' scores,
# the sum and count of its crop classifier's probabilities.
_MEAN, _COV, _PRED, _SCORE, _LAST, _BIRTH = slice(0, 4), slice(4, 7), slice(7, 9), 9, slice(10, 12), slice(12, 14)
_SCORE_SUM, _CLS_SUM, _CLS_N = 14, 15, 16
_N_FLOAT = 17
# Columns of the integer state: id (0 while tentative), matched frames, current run of matches,
# unmatched frames since the last match, frame of birth, frame of the last match, frames carried
# by the correlation filters since the last real detection, and a key that names the track from
# its birth (ids come only with confirmation; the lagged output follows tracks by key).
_ID, _HITS, _STREAK, _MISSES, _BORN, _LAST_HIT, _CARRIED, _KEY = 0, 1, 2, 3, 4, 5, 6, 7
_N_INT = 8
#: The scene-flow fit needs this many matched tracks.
_MIN_FLOW_TRACKS = 10
#: Detections a frame needs to update the running confidence quartile, and the update's rate per frame.
_MIN_SCORE_SAMPLE, _SCORE_SCALE_RATE = 8, 0.1
#: The most skipped frames one step predicts over (a source that stalled for longer leaves its tracks
#: where this many frames of motion take them: a walker does not keep a heading for seconds).
MAX_PREDICTED_GAP = 50


class _RowMaps(NamedTuple):
    """Constant maps that let one matrix product do a whole step on the tracks' float rows."""

    predict: np.ndarray  #: (F, F) Kalman predict of the (mean, cov) columns (predict_map), prediction too
    predict_offset: np.ndarray  #: (F,) its process noise
    birth_spread: np.ndarray  #: (2, F) a new track's point into its position, prediction, last-seen and birth
    birth_row: np.ndarray  #: (F,) the rest of a new track's row (kalman.initiate's covariance)
    birth_counts: np.ndarray  #: (I,) a new track's counters: one match, no id yet
    scene_step: np.ndarray  #: (F, F) identity with the coasting velocity decay, completed by the scene flow

    @classmethod
    def of(cls, config: TrackerConfig) -> _RowMaps:
        linear, offset = kalman.predict_map(config.kalman)
        predict, predict_offset = np.eye(_N_FLOAT), np.zeros(_N_FLOAT)
        state = slice(_MEAN.start, _COV.stop)  # the (mean, cov) row predict_map maps
        predict[state, state], predict_offset[state] = linear, offset
        predict[:, _PRED] = predict[:, 0:2]
        mean0, cov0 = kalman.initiate(np.zeros((1, 2)), config.kalman)
        birth_row = np.zeros(_N_FLOAT)
        birth_row[_MEAN], birth_row[_COV] = mean0[0], cov0[0]
        birth_spread = np.zeros((2, _N_FLOAT))
        for columns in (slice(0, 2), _PRED, _LAST, _BIRTH):
            birth_spread[:, columns] = np.eye(2)
        birth_counts = np.zeros(_N_INT, np.int64)
        birth_counts[[_HITS, _STREAK]] = 1
        scene_step = np.eye(_N_FLOAT)
        scene_step[2:4, 2:4] *= config.lifecycle.coast_velocity_decay
        return cls(predict, predict_offset, birth_spread, birth_row, birth_counts, scene_step)


class Tracker:
    """Online multi-point tracker.

    >>> from crowdtrack.track.config import with_overrides
    >>> t = Tracker(with_overrides(TrackerConfig(), {"confirmation.min_hits": 2}))
    >>> [len(t.step(FrameContext.of(f, [[10.0 + f, 20.0]]))) for f in (1, 2, 3)]
    [0, 1, 1]
    """

    def __init__(self, config: TrackerConfig = TrackerConfig(), classifier: CropClassifier | None = None) -> None:
        if config.classify and classifier is None:
            raise ConfigError("classify", "the crop classifier's validation needs a classifier (weights)")
        self.config = config
        self.classifier = classifier if config.classify else None
        self.filters = FilterBank(config.dcf) if config.ddcf else None
        self._maps = _RowMaps.of(config)
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids start again at 1)."""
        self._f = np.zeros((0, _N_FLOAT))
        self._i = np.zeros((0, _N_INT), np.int64)
        # confirmed tracks deleted in the last ``relink_frames`` frames: position, id, frame of last match
        self._lost_xy, self._lost_id, self._lost_frame = np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64)
        self.next_id = 1
        self.next_key = 1
        self.innovation_std = self.config.kalman.measurement_std
        self.score_quartile: float | None = None  # running upper quartile of the detections' confidences
        self.seen_detections = False
        self.last_index: int | None = None
        self._previous_features: np.ndarray | None = None
        if self.filters is not None:
            self.filters.clear()

    # Views of the state, one row per track.
    mean = property(lambda self: self._f[:, _MEAN], doc="(T, 4) Kalman state (px, py, vx, vy).")
    cov = property(lambda self: self._f[:, _COV], doc="(T, 3) per-axis covariance (pp, pv, vv).")
    predicted = property(lambda self: self._f[:, _PRED], doc="(T, 2) this frame's prediction.")
    score = property(lambda self: self._f[:, _SCORE], doc="(T,) confidence of the last matched detection.")
    out_id = property(lambda self: self._i[:, _ID], doc="(T,) id, 0 while tentative.")
    hits = property(lambda self: self._i[:, _HITS], doc="(T,) matched frames.")
    streak = property(lambda self: self._i[:, _STREAK], doc="(T,) current run of matched frames.")
    misses = property(lambda self: self._i[:, _MISSES], doc="(T,) unmatched frames since the last match.")

    @property
    def confirmed(self) -> np.ndarray:
        """(T,) bool: tracks that have an id."""
        return self._i[:, _ID] > 0

    def step(self, frame: FrameContext) -> TrackedPoints:
        """Advance by one frame and return the confirmed tracks to show in it.

        Raises:
            ValueError: when frames do not come in increasing order.
        """
        if self.last_index is not None and frame.index <= self.last_index:
            raise ValueError(f"frame {frame.index} after frame {self.last_index}: frames must increase")
        # frames skipped since the last step (a live source that fell behind): the motion model takes
        # the larger step, one prediction per frame of it
        skipped = frame.index - self.last_index - 1 if self.last_index is not None else 0
        self.last_index = frame.index
        if self.config.scores.reference > 0:
            self._follow_score_scale(frame.scores)
        if len(self._f):
            if frame.warp is not None:
                self._f[:, _MEAN], self._f[:, _COV] = kalman.warp(self.mean, self.cov, frame.warp)
            for _ in range(1 + min(skipped, MAX_PREDICTED_GAP)):  # a loop over skipped frames, not people
                self._f = self._f @ self._maps.predict
                self._f += self._maps.predict_offset
        track_det = self._associate(frame)
        measured, update_det = frame, track_det
        if self.filters is not None:  # track_det gains the real detections the filters took
            measured, update_det, track_det = self._carry(frame, track_det)
        self._update(measured, update_det)
        if self.filters is not None:  # frames carried by a filter in a row, since the last real detection
            carried = self._i[:, _CARRIED]
            carried += (update_det >= 0) & (track_det < 0)
            carried[track_det >= 0] = 0
        if self.config.lifecycle.duplicate_radius > 0:
            self._merge_duplicates(frame, track_det)
        self._confirm(frame)
        self._delete(frame)
        self._birth(frame, track_det)
        self.seen_detections = self.seen_detections or len(frame.points) > 0
        return self._output(frame)

    def _follow_score_scale(self, scores: np.ndarray) -> None:
        """Scale the confidence thresholds to this detector: ``low_score`` and
        ``confirm_min_mean_score`` were set for detections whose upper quartile of confidence is
        ``score_reference``; they are multiplied by the running upper quartile of this frame's and
        earlier frames' confidences over it (frames with fewer than ``_MIN_SCORE_SAMPLE``
        detections do not count). Why the upper quartile: a quarter or more of a localiser's peaks
        can be clutter, which drags a median down, while the top quarter is people's.
        """
        if len(scores) < _MIN_SCORE_SAMPLE:
            return
        k = (3 * len(scores)) // 4
        quartile = float(np.partition(scores, k)[k])
        if self.score_quartile is None:
            self.score_quartile = quartile
        else:
            self.score_quartile += _SCORE_SCALE_RATE * (quartile - self.score_quartile)

    @property
    def score_ratio(self) -> float:
        """The confidence thresholds' scale: the running upper quartile over ``score_reference``
        (1 while there is none, or with absolute thresholds)."""
        if self.score_quartile is None:
            return 1.0
        return self.score_quartile / self.config.scores.reference

    def base_gate(self, altitude_m: float | None) -> float:
        """Gate radius of a track matched in the last frame, px."""
        cfg = self.config
        base = cfg.gate.radius_px
        if cfg.gate.altitude and altitude_m is not None:
            base = max(cfg.gate.radius_px, cfg.gate.radius_px * cfg.gate.altitude_ref_m / altitude_m)  # the paper's ALT
        if cfg.gate.adaptive_sigmas > 0:  # never tighter than the measured detection noise allows
            base = max(base, cfg.gate.adaptive_sigmas * self.innovation_std)
        return base

    def gate_radius(self, altitude_m: float | None) -> np.ndarray:
        """(T,) gate radius of every track, px."""
        cfg = self.config
        base = self.base_gate(altitude_m)
        if cfg.gate.coast_growth_px == 0:
            return np.full(len(self._f), base)
        grown = self._i[:, _MISSES] * cfg.gate.coast_growth_px + base
        return np.minimum(grown, max(base, cfg.gate.max_radius_px * base / cfg.gate.radius_px), out=grown)

    def _associate(self, frame: FrameContext) -> np.ndarray:
        """(T,) index of the detection each track takes, or -1.

        One gate search for all detections; with ``low_score`` the pairs of confident detections
        are matched first, then those of weak detections with the confirmed tracks still free.
        """
        cfg = self.config
        track_det = np.full(len(self._f), -1)
        if len(self._f) == 0 or len(frame.points) == 0:
            return track_det
        predicted = self.predicted
        radius = self.gate_radius(frame.altitude_m)
        t, d, dist = gated_pairs(predicted, radius, frame.points)
        r = radius.take(t)
        if cfg.gate.gain_power != 1.0:  # squared: the Gaussian likelihood's ranking, no ties between crossing pairs
            r, dist = r ** cfg.gate.gain_power, dist ** cfg.gate.gain_power
        gain = r - dist
        if cfg.gate.relative_gain:  # how far inside its own gate, as a share of the gate
            gain /= r
        track_x, det_x = predicted[:, 0], frame.points[:, 0]

        def match(pairs: np.ndarray) -> None:
            if len(pairs):
                chosen = pairs.take(best_matching(t.take(pairs), d.take(pairs), gain.take(pairs), track_x, det_x))
                track_det[t.take(chosen)] = d.take(chosen)

        if cfg.scores.low_score == 0:
            match(np.arange(len(t)))
            return track_det
        weak = frame.scores.take(d) < cfg.scores.low_score * self.score_ratio
        match((~weak).nonzero()[0])
        match((weak & (track_det.take(t) < 0) & (self._i[:, _ID].take(t) > 0)).nonzero()[0])
        return track_det

    def _carry(self, frame: FrameContext, track_det: np.ndarray) -> tuple[FrameContext, np.ndarray, np.ndarray]:
        """The correlation filters' step (DDCF) for the confirmed tracks left without a detection.

        Returns the frame to update the tracks with (its detections followed by the filters'
        pseudo-detections, at the tracks' last confidences), ``track_det`` for that update (with
        the pseudo-detections) and ``track_det`` with only the frame's own detections (for births).
        """
        if frame.features is None:
            raise ValueError(f"frame {frame.index}: the correlation filters need the localiser's features")
        previous, self._previous_features = self._previous_features, frame.features
        if previous is None or previous.shape != frame.features.shape:
            return frame, track_det, track_det
        width = frame.frame_size[0] if frame.frame_size is not None else (
            frame.image.shape[1] if frame.image is not None else None)
        if width is None:
            raise ValueError(f"frame {frame.index}: the correlation filters need the frame size (or the image)")
        # confirmed, no detection, and not yet carried for max_frames since their last real detection
        # (the filter's own frame count starts again with every new filter)
        lost = ((track_det < 0) & (self._i[:, _ID] > 0)
                & (self._i[:, _CARRIED] < self.config.dcf.max_frames)).nonzero()[0]
        if len(lost) == 0:
            self.filters.clear()
            return frame, track_det, track_det
        free = _untaken(len(frame.points), track_det).nonzero()[0]
        got = carry(self.filters, self._i[lost, _ID], self._f[lost, _PRED], self.gate_radius(frame.altitude_m)[lost],
                    previous, frame.features, frame.features.shape[2] / width, object_radius(frame.altitude_m),
                    frame.points.take(free, axis=0), last_seen=self._f[lost, _LAST], warp=frame.warp)
        track_det = track_det.copy()
        hit = got.detection >= 0
        track_det[lost[hit]] = free.take(got.detection[hit])
        carried = np.isfinite(got.pseudo[:, 0]).nonzero()[0]
        if len(carried) == 0:
            return frame, track_det, track_det
        update_det = track_det.copy()
        update_det[lost[carried]] = len(frame.points) + np.arange(len(carried))
        measured = replace(frame, points=np.concatenate([frame.points, got.pseudo[carried]]),
                           scores=np.concatenate([frame.scores, self._f[lost[carried], _SCORE]]))
        return measured, update_det, track_det

    def _update(self, frame: FrameContext, track_det: np.ndarray) -> None:
        hit = track_det >= 0
        matched = hit.nonzero()[0]
        if len(matched):
            det = track_det.take(matched)
            rows, z = self._f.take(matched, axis=0), frame.points.take(det, axis=0)
            self._track_innovation(z - rows[:, _PRED])
            rows[:, _MEAN], rows[:, _COV] = kalman.update(rows[:, _MEAN], rows[:, _COV], z, self.config.kalman)
            rows[:, _SCORE] = frame.scores.take(det)
            rows[:, _SCORE_SUM] += rows[:, _SCORE]
            rows[:, _LAST] = rows[:, 0:2]
            if self.config.lifecycle.scene_flow and len(matched) >= _MIN_FLOW_TRACKS:
                self._follow_scene(rows)
            self._f[matched] = rows
        counts, h = self._i, hit.view(np.int8)
        counts[:, _HITS] += h
        counts[:, _STREAK] += 1
        counts[:, _STREAK] *= h
        counts[:, _MISSES] += 1
        counts[matched, _MISSES] = 0
        counts[matched, _LAST_HIT] = frame.index
        if self.classifier is not None and len(matched):
            self._classify(frame, matched, track_det.take(matched))

    def _merge_duplicates(self, frame: FrameContext, track_det: np.ndarray) -> None:
        """One person, one track: a track left without a detection (``track_det`` holds the real
        ones) that sits within ``duplicate_radius`` base gates of a track that got one is the same
        person, and the junior of the two goes (ByteTrack's and BoT-SORT's duplicate removal, on
        points; the senior is the confirmed one, then the one with more matches).

        When the senior is the one left without the detection, it takes the junior's updated state
        and the match, so the person keeps the older id. Why it is needed: a track that loses its
        person while a new one starts on them coasts on, and with camera motion compensation its
        prediction stays on the person, so the two share the detections frame by frame and the
        person's id flickers between them (ID switches that CMC, by keeping tracks right, made).
        """
        hit = track_det >= 0
        lost, held = (~hit).nonzero()[0], hit.nonzero()[0]
        if len(lost) == 0 or len(held) == 0:
            return
        radius = self.config.lifecycle.duplicate_radius * self.base_gate(frame.altitude_m)
        lost_xy, held_xy = self._f[lost, 0:2], self._f[held, 0:2]
        u, m, dist = gated_pairs(lost_xy, np.full(len(lost), radius), held_xy)
        if len(u) == 0:
            return
        chosen = best_matching(u, m, radius - dist, lost_xy[:, 0], held_xy[:, 0])  # closest pairs, one to one
        u, m = lost.take(u.take(chosen)), held.take(m.take(chosen))
        seniority = (self._i[:, _ID] > 0) * (1 << 40) + self._i[:, _HITS]
        takes_over = seniority.take(u) > seniority.take(m)
        heir, junior = u.compress(takes_over), m.compress(takes_over)
        if len(heir):
            for columns in (_MEAN, _COV, _SCORE, _LAST):
                self._f[heir, columns] = self._f[junior, columns]
            self._f[heir, _SCORE_SUM] += self._f[junior, _SCORE]
            self._i[heir, _HITS] += 1
            self._i[heir, _STREAK] = 1
            self._i[heir, _MISSES] = self._i[heir, _CARRIED] = 0
            self._i[heir, _LAST_HIT] = frame.index
        self._drop_rows(np.concatenate([junior, u.compress(~takes_over)]), np.zeros(0, np.int64))

    def _classify(self, frame: FrameContext, matched: np.ndarray, det: np.ndarray) -> None:
        """The crop classifier on the tentative tracks about to be confirmed, at their detections.

        A tentative track whose match count has passed ``min_hits - classify_frames`` (the paper's
        ``N_active >= N_thresh - 3`` before the match is counted: the last 3 matches before it is
        due) gets its crop classified; ``_confirm`` reads the mean. All such crops of the frame go
        through the network in one batch.
        """
        cfg = self.config
        counts = self._i.take(matched, axis=0)
        counter = counts[:, _STREAK if cfg.confirmation.consecutive_hits else _HITS]
        due_after = cfg.confirmation.min_hits - cfg.confirmation.classify_frames
        due = ((counts[:, _ID] == 0) & (counter > due_after)).nonzero()[0]
        if len(due) == 0:
            return
        if frame.image is None:
            raise ValueError(f"frame {frame.index}: the crop classifier needs the frame's image")
        rows = matched.take(due)
        prob = self.classifier.probabilities(frame.image, frame.points.take(det.take(due), axis=0),
                                             object_radius(frame.altitude_m))
        self._f[rows, _CLS_SUM] += prob
        self._f[rows, _CLS_N] += 1.0

    def _follow_scene(self, matched_rows: np.ndarray) -> None:
        """Move what was not measured in this frame with the scene.

        The scene's image motion is an affine field of position fitted by least squares to the
        velocities of the tracks just matched (``matched_rows``, their updated float rows: camera
        pan, turn and climb; people walking in all directions average out, a procession adds its
        common flow). Unmatched tracks' velocities relax towards the field at their position by
        ``coast_velocity_decay`` per frame, so a person lost for a while is predicted to move with
        the scene instead of extrapolating a noisy velocity for many frames, and the points
        relinking compares (last-seen positions of lost and coasting tracks, birth points) ride
        with the scene, so a moving camera does not carry them away from their people.

        The caller writes ``matched_rows`` back over their tracks' rows afterwards, so the map of
        the unmatched tracks is applied to every row in one product (cheaper than selecting rows)
        and only the birth points of ``matched_rows`` are moved here.
        """
        n = len(matched_rows)
        # Position-position and position-velocity scatter, centred, from one product and one sum
        # (positions are at most a few thousand px: the float64 cancellation costs nothing here).
        total = matched_rows[:, 0:4].sum(axis=0).tolist()
        raw = (matched_rows[:, 0:2].T @ matched_rows[:, 0:4]).tolist()
        (sxx, sxy, sxu, sxv), (_, syy, syu, syv) = ([m - p * q / n for m, q in zip(row, total, strict=True)]
                                                    for row, p in zip(raw, total[:2], strict=True))
        det = sxx * syy - sxy * sxy
        if det <= 1e-9 * sxx * syy:  # the tracks lie on a line: no field
            return
        # The field: velocity = p @ [[a, b], [c, d]] + (tu, tv); a point riding it moves to p @ ride + t.
        a, b = (syy * sxu - sxy * syu) / det, (syy * sxv - sxy * syv) / det
        c, d = (sxx * syu - sxy * sxu) / det, (sxx * syv - sxy * sxv) / det
        px, py, u, v = (x / n for x in total)
        tu, tv = u - px * a - py * c, v - px * b - py * d
        ride = ((1 + a, b), (c, 1 + d))
        k = self.config.lifecycle.coast_velocity_decay
        # One affine map of a float row: velocity -> k v + (1 - k) field(p); last-seen and birth
        # points ride the field.
        step = self._maps.scene_step.copy()  # the identity, k on the velocity
        step[0:2, 2:4] = ((1 - k) * a, (1 - k) * b), ((1 - k) * c, (1 - k) * d)
        step[_LAST, _LAST] = step[_BIRTH, _BIRTH] = ride
        shift = np.zeros(_N_FLOAT)
        shift[2:4], shift[_LAST], shift[_BIRTH] = ((1 - k) * tu, (1 - k) * tv), (tu, tv), (tu, tv)
        self._f = self._f @ step
        self._f += shift
        matched_rows[:, _BIRTH] = matched_rows[:, _BIRTH] @ step[_BIRTH, _BIRTH] + (tu, tv)
        if len(self._lost_xy):
            self._lost_xy = self._lost_xy @ step[_BIRTH, _BIRTH] + (tu, tv)

    def _track_innovation(self, innovation: np.ndarray) -> None:
        """Running robust estimate of the per-axis gap between predictions and their detections, px.

        The median absolute innovation of the frame (1.4826 x MAD for a Gaussian), smoothed over
        about 20 frames; it measures detector jitter plus motion the filter does not foresee.
        """
        if self.config.gate.adaptive_sigmas > 0 and len(innovation) >= 10:
            gaps = np.abs(innovation).ravel()
            frame_std = 1.4826 * float(np.partition(gaps, len(gaps) // 2)[len(gaps) // 2])  # the (upper) median
            self.innovation_std += 0.05 * (frame_std - self.innovation_std)

    def _confirm(self, frame: FrameContext) -> None:
        counts = self._i
        cfg = self.config
        hits = counts[:, _STREAK if cfg.confirmation.consecutive_hits else _HITS]
        ready = (hits >= cfg.confirmation.min_hits) & (counts[:, _ID] == 0)
        if cfg.confirmation.min_mean_score > 0:  # seen often enough and, on average, confidently enough
            ready &= self._f[:, _SCORE_SUM] >= cfg.confirmation.min_mean_score * self.score_ratio * counts[:, _HITS]
        new = ready.nonzero()[0]
        if len(new) and self.classifier is not None:  # validated by the crop classifier, or dropped
            cls_sum, cls_n = self._f[new, _CLS_SUM], self._f[new, _CLS_N]
            valid = (cls_n > 0) & (cls_sum > cfg.confirmation.classify_min_prob * cls_n)
            if not valid.all():
                new = self._drop_rows(new.compress(~valid), new.compress(valid))
        if len(new) == 0:
            return
        if cfg.relinking.frames > 0:
            new = self._relink(new, frame)  # may drop rows: self._i is a new array then
        self._i[new, _ID] = np.arange(self.next_id, self.next_id + len(new))
        self.next_id += len(new)

    def _relink(self, new: np.ndarray, frame: FrameContext) -> np.ndarray:
        """Give newly confirmed tracks the ids of the people they continue; return those left without.

        A candidate is a confirmed track that lost its detections before the new track was born,
        still coasting or deleted within ``relink_frames``. It continues as the new track when the
        new track started within ``gate + relink_speed_px * gap`` of where the candidate was last
        seen, ``gap`` frames after (with ``relink_gate_scaled`` the walking allowance grows with the
        gate, so lower down a person may cover more pixels); the closest such pairs win (the
        tracker's own assignment).
        The old track's row is dropped: its person has a new filter now.
        """
        cfg = self.config
        coasting = ((self._i[:, _ID] > 0) & (self._i[:, _MISSES] > 0)).nonzero()[0]
        n_alive = len(coasting)
        cand_xy = np.concatenate([self._f[coasting, _LAST], self._lost_xy])
        if len(cand_xy) == 0:
            return new
        cand_seen = np.concatenate([self._i[coasting, _LAST_HIT], self._lost_frame])
        base = self.base_gate(frame.altitude_m)
        birth_xy, born = self._f[new, _BIRTH], self._i[new, _BORN]
        speed = cfg.relinking.speed_px * (base / cfg.gate.radius_px if cfg.relinking.gate_scaled else 1.0)
        near = base * cfg.relinking.base_scale
        c, n, dist = gated_pairs(cand_xy, near + speed * (frame.index - cand_seen), birth_xy)
        gap = born.take(n) - cand_seen.take(c)
        reach = gap * speed + near
        pairs = ((gap > 0) & (gap <= cfg.relinking.frames) & (dist < reach)).nonzero()[0]
        if len(pairs) == 0:
            return new
        chosen = pairs.take(best_matching(c.take(pairs), n.take(pairs), (reach - dist).take(pairs), cand_xy[:, 0],
                                          birth_xy[:, 0]))
        c, n = c.take(chosen), n.take(chosen)
        alive = c < n_alive
        cand_id = np.concatenate([self._i[coasting, _ID], self._lost_id])
        self._i[new.take(n), _ID] = cand_id.take(c)
        keep_lost = np.ones(len(self._lost_id), dtype=bool)
        keep_lost[c.compress(~alive) - n_alive] = False
        self._forget(keep_lost)
        left = np.ones(len(new), dtype=bool)
        left[n] = False
        new = new.compress(left)
        return self._drop_rows(coasting.take(c.compress(alive)), new)

    def _drop_rows(self, drop: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Delete the tracks in rows ``drop``; return ``rows`` (others, kept) renumbered."""
        keep = np.ones(len(self._i), dtype=bool)
        keep[drop] = False
        self._f, self._i = self._f.compress(keep, axis=0), self._i.compress(keep, axis=0)
        return rows - (~keep).cumsum().take(rows)  # rows after removed ones move up

    def _forget(self, keep: np.ndarray) -> None:
        self._lost_xy, self._lost_id = self._lost_xy.compress(keep, axis=0), self._lost_id.compress(keep)
        self._lost_frame = self._lost_frame.compress(keep)

    def _delete(self, frame: FrameContext) -> None:
        cfg = self.config
        now = frame.index
        misses = self._i[:, _MISSES]
        if cfg.lifecycle.tentative_max_age == cfg.lifecycle.max_age:
            keep = misses <= cfg.lifecycle.max_age
        else:
            keep = misses <= np.where(self._i[:, _ID] > 0, cfg.lifecycle.max_age, cfg.lifecycle.tentative_max_age)
        if cfg.lifecycle.drop_outside and frame.frame_size is not None and len(keep):
            width, height = frame.frame_size
            x, y = self._f[:, 0], self._f[:, 1]  # an unmatched track sits at its prediction
            keep &= (misses == 0) | ((x >= 0) & (x < width) & (y >= 0) & (y < height))
        if cfg.relinking.frames > 0:
            if len(self._lost_id):
                self._forget(now - self._lost_frame <= cfg.relinking.frames)
            gone = (~keep & (self._i[:, _ID] > 0)).nonzero()[0]
            if len(gone):
                self._lost_xy = np.concatenate([self._lost_xy, self._f[gone, _LAST]])
                self._lost_id = np.concatenate([self._lost_id, self._i[gone, _ID]])
                self._lost_frame = np.concatenate([self._lost_frame, self._i[gone, _LAST_HIT]])
        if not keep.all():
            self._f, self._i = self._f.compress(keep, axis=0), self._i.compress(keep, axis=0)

    def _birth(self, frame: FrameContext, track_det: np.ndarray) -> None:
        """New tracks at the confident detections no track took."""
        cfg = self.config
        free = _untaken(len(frame.points), track_det)
        if cfg.scores.low_score > 0:
            free &= frame.scores >= cfg.scores.low_score * self.score_ratio
        new = free.nonzero()[0]
        n = len(new)
        if n == 0:
            return
        # kalman.initiate's states, the point also as prediction, last-seen and birth point: one product.
        rows = frame.points.take(new, axis=0) @ self._maps.birth_spread
        rows += self._maps.birth_row
        rows[:, _SCORE] = rows[:, _SCORE_SUM] = frame.scores.take(new)
        counts = np.empty((n, _N_INT), np.int64)
        counts[:] = self._maps.birth_counts
        counts[:, _BORN] = counts[:, _LAST_HIT] = frame.index
        counts[:, _KEY] = np.arange(self.next_key, self.next_key + n)
        self.next_key += n
        if cfg.confirmation.first_frame and not self.seen_detections:
            counts[:, _ID] = np.arange(self.next_id, self.next_id + n)
            self.next_id += n
        self._f, self._i = np.concatenate([self._f, rows]), np.concatenate([self._i, counts])
        if cfg.confirmation.min_hits <= 1:  # confirmed at birth
            self._confirm(frame)

    def rows(self) -> TrackRows:
        """Every track after the last step, tentative ones too: what the lagged output
        (:mod:`crowdtrack.track.lag`) needs to settle a frame with hindsight."""
        i, f = self._i, self._f
        return TrackRows(self.last_index or 0, i[:, _KEY].copy(), i[:, _ID].copy(), f[:, 0:2].copy(),
                         f[:, _PRED].copy(), i[:, _MISSES] == 0, f[:, _SCORE].copy(), i[:, _HITS].copy(),
                         i[:, _MISSES].copy())

    def _output(self, frame: FrameContext) -> TrackedPoints:
        cfg = self.config
        shown = ((self._i[:, _ID] > 0) & (self._i[:, _MISSES] <= cfg.output.coasting)).nonzero()[0]
        shown = shown.take(self._i[:, _ID].take(shown).argsort())
        counts, rows = self._i.take(shown, axis=0), self._f.take(shown, axis=0)
        xy = rows[:, _PRED] if cfg.output.prediction else rows[:, 0:2]  # newborns: at their detection
        misses, score = counts[:, _MISSES], rows[:, _SCORE]
        if cfg.output.coast_score_decay < 1.0:
            score = score * cfg.output.coast_score_decay ** misses
        if cfg.output.evidence_hits > 0:
            score = score * (counts[:, _HITS] / (counts[:, _HITS] + cfg.output.evidence_hits))
        return TrackedPoints(frame=frame.index, id=counts[:, _ID], xy=xy, score=score, coasting=misses > 0)


def _untaken(n: int, track_det: np.ndarray) -> np.ndarray:
    """(n,) bool: the frame's detections that no track took (``track_det``: each track's, or -1)."""
    taken = np.zeros(n + 1, dtype=bool)
    taken[track_det] = True  # -1, no detection, marks the spare last slot
    return ~taken[:-1]
