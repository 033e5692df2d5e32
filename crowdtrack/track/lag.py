"""Bounded-lag output: each frame written a fixed number of frames late, with what hindsight settles.

An online tracker must decide about a frame when the frame arrives: a person appears, and until
their track is confirmed (25 matched frames in the ``crowdtrack`` preset) nothing is shown; a person
is lost, and their track coasts at its prediction, shown where they may or may not be. A user
watching a recording, or a control room watching a live feed a couple of seconds behind, can let
the tracker wait ``lag`` frames before it writes a frame, and then write what the frames since have
settled:

* a track confirmed within the lag is written back from its first detection, so a person is drawn,
  and counted in view, from the frame they appeared (a track that never confirms is never written);
* a position the tracker showed while a track coasted (for at most ``OutputConfig.coasting``
  frames: the paper's presets show none) is settled by what became of the track (of
  its id: a relinked track continues it): matched again within the lag, it is kept and corrected,
  the prediction plus the error found at the new match spread over the gap in proportion to the
  time since the last match (a constant-velocity track's error grows linearly, and the
  fixed-interval smoother's correction of the predictions is this ramp); deleted unfound within
  the lag, it is dropped; still coasting, undecided, it is kept as shown. (Dropping the undecided
  ones too raised HOTA by 0.01-0.04 on the replay benchmark's sets but tripled the ID switches:
  CLEAR then sees every person whose track was lost for longer than the lag change ids.)
* matched positions are written as the tracker corrected them, and every frame's confidence is its
  detection's times the evidence the track has gathered by the time the frame is written
  (``OutputConfig.evidence_hits``), so the frames written back rank with the rest of their track.

Memory and work per frame are bounded by the lag: the last ``lag + 1`` frames' track rows are kept
(a few hundred rows each), and settling a frame is a handful of array operations over them, no loop
over people. ``lag = 0`` is the strict online output of the paper (the tracker's own frames, as it
shows them).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, TrackedPoints, TrackRows

#: The lag of files and streams unless the user says otherwise, s.
DEFAULT_LAG_S = 2.0
#: Presets that reproduce the paper (or the authors' code): strictly online unless asked otherwise.
ONLINE_PRESETS = ("paper", "paper-alt", "reference")
#: The per-track columns of ``TrackRows`` (every field but ``frame``), as a checkpoint keeps them.
_ROW_COLUMNS = tuple(f.name for f in fields(TrackRows) if f.name != "frame")


def default_lag_s(preset: str) -> float:
    """The lag a preset runs with by default: the paper's presets strictly online (0), ours 2 s.

    >>> default_lag_s("crowdtrack"), default_lag_s("paper")
    (2.0, 0.0)
    """
    return 0.0 if preset in ONLINE_PRESETS else DEFAULT_LAG_S


def lag_frames(lag_s: float, fps: float) -> int:
    """The lag in whole frames for ``lag_s`` seconds of a video at ``fps``.

    >>> lag_frames(2.0, 25.0), lag_frames(0.0, 30.0), lag_frames(2.0, 29.97)
    (50, 0, 60)

    Raises:
        ConfigError: for a negative, infinite or NaN lag.
    """
    if not (np.isfinite(lag_s) and 0 <= lag_s <= 3600):
        raise ConfigError("--lag", f"must be a number of seconds in [0, 3600], got {lag_s}")
    return int(round(lag_s * fps))


@dataclass(frozen=True, slots=True)
class _Window:
    """The kept frames' rows stacked: one entry per (frame, track)."""

    frame: np.ndarray
    key: np.ndarray
    id: np.ndarray
    xy: np.ndarray
    predicted: np.ndarray
    matched: np.ndarray
    score: np.ndarray
    misses: np.ndarray


class LaggedOutput:
    """A tracker whose output is written ``lag`` frames late, settled by what came after (see the
    module docstring).

    ``step`` returns the newest frame as the tracker shows it now (the provisional view: a live
    display can draw it at once) and the frames that are now settled (one per step once ``lag``
    frames have passed); ``flush`` settles the rest when the source ends.

    >>> from crowdtrack.track.config import preset, with_overrides
    >>> lagged = LaggedOutput(Tracker(with_overrides(preset("paper"), {"confirmation.min_hits": 3})), lag=5)
    >>> settled = [s for f in range(1, 9) for s in lagged.step(FrameContext.of(f, [[10.0 + f, 20.0]]))[1]]
    >>> settled += lagged.flush()
    >>> [len(s) for s in settled]  # confirmed at frame 3, written back from frame 1
    [1, 1, 1, 1, 1, 1, 1, 1]
    """

    def __init__(self, tracker: Tracker, lag: int) -> None:
        if lag < 0:
            raise ConfigError("lag", f"must be >= 0 frames, got {lag}")
        self.tracker, self.lag = tracker, lag
        self.hold = tracker.config.output.coasting
        self._rows: deque[TrackRows] = deque()
        self._evidence = tracker.config.output.evidence_hits
        self._decay = tracker.config.output.coast_score_decay
        # by key (keys are 1, 2, ... in order of birth): the id (0 while tentative) and the latest hits
        self._key_id = np.zeros(1024, np.int64)
        self._key_hits = np.zeros(1024, np.int64)

    def step(self, frame: FrameContext) -> tuple[TrackedPoints, list[TrackedPoints]]:
        """Step the tracker; return the frame as shown now and the frames settled by it."""
        shown = self.tracker.step(frame)
        if self.lag == 0:
            return shown, [shown]
        rows = self.tracker.rows()
        self._remember(rows)
        self._rows.append(rows)
        settled = []
        while len(self._rows) > self.lag:
            settled.append(self._settle())
        return shown, settled

    def flush(self) -> list[TrackedPoints]:
        """Settle every frame still waiting (the source has ended: nothing more will be seen)."""
        out = []
        while self._rows:
            out.append(self._settle())
        return out

    def state(self) -> dict[str, np.ndarray]:
        """The frames still waiting and what is remembered of each track, as plain arrays (for a
        checkpoint: :meth:`load_state` on a fresh ``LaggedOutput`` of the same tracker takes it up)."""
        rows = list(self._rows)
        cat = np.concatenate
        state = {"frames": np.array([r.frame for r in rows], np.int64),
                 "sizes": np.array([len(r) for r in rows], np.int64),
                 "key_id": self._key_id, "key_hits": self._key_hits}
        for name in _ROW_COLUMNS:
            parts = [getattr(r, name) for r in rows]
            state[f"rows.{name}"] = cat(parts) if parts else np.zeros((0, 2) if name in ("xy", "predicted") else 0)
        return state

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Take up :meth:`state` (the tracker itself is restored by its own snapshot).

        Raises:
            KeyError, ValueError: a state that is not one of :meth:`state`'s.
        """
        frames, sizes = np.asarray(state["frames"], np.int64), np.asarray(state["sizes"], np.int64)
        if frames.shape != sizes.shape or (sizes < 0).any():
            raise ValueError("the waiting frames do not match their sizes")
        bounds = np.r_[0, np.cumsum(sizes)]
        columns = {name: np.asarray(state[f"rows.{name}"]) for name in _ROW_COLUMNS}
        if any(len(c) != bounds[-1] for c in columns.values()):
            raise ValueError("the waiting rows do not match their frames")
        self._rows = deque(TrackRows(int(f), **{k: c[lo:hi] for k, c in columns.items()})
                           for f, lo, hi in zip(frames, bounds[:-1], bounds[1:], strict=True))
        self._key_id = np.asarray(state["key_id"], np.int64).copy()
        self._key_hits = np.asarray(state["key_hits"], np.int64).copy()

    def _remember(self, rows: TrackRows) -> None:
        """Each key's id (ids only ever go from 0 to the track's id) and latest hits."""
        need = int(self.tracker.next_key)
        if need > len(self._key_id):
            size = max(need, 2 * len(self._key_id))
            self._key_id = np.concatenate([self._key_id, np.zeros(size - len(self._key_id), np.int64)])
            self._key_hits = np.concatenate([self._key_hits, np.zeros(size - len(self._key_hits), np.int64)])
        np.maximum.at(self._key_id, rows.key, rows.id)
        self._key_hits[rows.key] = rows.hits

    def _window(self) -> _Window:
        rows = list(self._rows)
        cat = np.concatenate
        frame = cat([np.full(len(r), r.frame, np.int64) for r in rows])
        return _Window(frame, cat([r.key for r in rows]), cat([r.id for r in rows]),
                       cat([r.xy for r in rows]).reshape(-1, 2), cat([r.predicted for r in rows]).reshape(-1, 2),
                       cat([r.matched for r in rows]), cat([r.score for r in rows]), cat([r.misses for r in rows]))

    def _settle(self) -> TrackedPoints:
        """Write the oldest kept frame as the frames after it settle it, and forget it."""
        oldest = self._rows[0]
        index = oldest.frame
        w = self._window()
        track_id = self._key_id[w.key]
        n_old = len(oldest)
        here = (track_id[:n_old] > 0).nonzero()[0]  # the oldest frame's rows come first in the window
        observed = here[w.matched[here]]
        coasting = here[~w.matched[here]]
        coasting = coasting[w.misses[coasting] <= self.hold]  # shown while coasting at all (OutputConfig.coasting)
        # an id seen matched in this frame (by any of its keys) needs no coasting position
        coasting = coasting[~np.isin(track_id[coasting], track_id[observed])]
        gap_xy, gap_score, gap_rows = self._fill_gaps(w, track_id, coasting, index)
        held = self._held(w, coasting[~np.isin(coasting, gap_rows)])
        rows = np.concatenate([observed, gap_rows, held])
        xy = np.concatenate([w.xy[observed], gap_xy, w.xy[held]]).reshape(-1, 2)
        score = np.concatenate([w.score[observed], gap_score, w.score[held] * self._decay ** w.misses[held]])
        coasted = np.concatenate([np.zeros(len(observed), bool), np.ones(len(gap_rows) + len(held), bool)])
        ids = track_id[rows]
        # one row per id (two keys of one id matched in one frame: the first, the older key, stays)
        order = np.lexsort((w.key[rows], ids))
        ids, rows, xy, score, coasted = ids[order], rows[order], xy[order], score[order], coasted[order]
        first = np.r_[True, ids[1:] != ids[:-1]] if len(ids) else np.zeros(0, bool)
        ids, rows, xy, score, coasted = ids[first], rows[first], xy[first], score[first], coasted[first]
        if self._evidence > 0:
            hits = self._key_hits[w.key[rows]]
            score = score * (hits / (hits + self._evidence))
        self._rows.popleft()
        return TrackedPoints(frame=index, id=ids, xy=xy, score=score, coasting=coasted)

    def _held(self, w: _Window, unsettled: np.ndarray) -> np.ndarray:
        """The coasting rows no later match settled that are still shown as the tracker showed them:
        their track is still alive now (neither found again nor gone: undecided)."""
        if self.hold == 0 or len(unsettled) == 0:
            return np.zeros(0, np.int64)
        return unsettled[np.isin(w.key[unsettled], self._rows[-1].key)]

    def _fill_gaps(self, w: _Window, track_id: np.ndarray, coasting: np.ndarray, index: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Corrected positions of the coasting rows ``coasting`` (of frame ``index``) whose id is matched
        again later in the window, their confidences and their rows; the others are dropped."""
        empty = np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        if len(coasting) == 0:
            return empty
        later = ((w.frame > index) & w.matched & (track_id > 0)).nonzero()[0]
        if len(later) == 0:
            return empty
        # the first later match of each id: rows sorted by (id, frame), the first of each id
        later = later[np.lexsort((w.frame[later], track_id[later]))]
        ids = track_id[later]
        first = np.r_[True, ids[1:] != ids[:-1]]
        found_rows, found_ids = later[first], ids[first]
        pos = np.minimum(np.searchsorted(found_ids, track_id[coasting]), len(found_ids) - 1)
        kept = found_ids[pos] == track_id[coasting]
        coasting, found = coasting[kept], found_rows[pos[kept]]
        if len(coasting) == 0:
            return empty
        # The error found at the re-match: where the track was matched, against where the coasting
        # track predicted the person then: the same key's prediction at that frame, or, when another
        # key of the id (a relinked track) took the person, the coasting key's own row there.
        reference = w.predicted[found].copy()
        other = (w.key[found] != w.key[coasting]).nonzero()[0]
        if len(other):
            span = int(w.key.max()) + 1
            code = w.frame * span + w.key
            order = np.argsort(code, kind="stable")
            want = w.frame[found[other]] * span + w.key[coasting[other]]
            at = np.minimum(np.searchsorted(code[order], want), len(order) - 1)
            hit = code[order][at] == want
            reference[other] = np.where(hit[:, None], w.xy[order[at]], w.xy[coasting[other]])
        error = w.xy[found] - reference
        since = w.misses[coasting].astype(np.float64)  # frames since the last match
        until = (w.frame[found] - index).astype(np.float64)
        share = since / (since + until)
        xy = w.xy[coasting] + share[:, None] * error
        score = w.score[coasting] * self._decay ** w.misses[coasting]
        return xy, score, coasting
