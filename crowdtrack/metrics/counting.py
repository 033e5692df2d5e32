"""Counting errors: the per-frame count of people in view, and why the unique count is off.

Two questions a crowd-safety officer asks of a tracker, and the metrics that answer them:

**How many people are in view now?** (:class:`FrameCounts`.) For every frame ``t = 1 .. F`` of a
sequence, ``gt_t`` is the number of annotated ground-truth rows of that frame (rows with
``int(conf) == 0`` are ignored, as everywhere in the evaluation) and ``pred_t`` the number of
predicted rows of that frame. Every frame counts, those with nobody in view included (an error
of 0 when nothing is predicted there, else one per phantom person). Per sequence:

* ``Count-MAE = mean_t |pred_t - gt_t|``, people;
* ``Count-nMAE = mean_t |pred_t - gt_t| / max(gt_t, 1)``: the relative error of each frame, then
  the mean over frames. It is the error of the number on the screen as a fraction of the true
  number, frame by frame, which is what the reader of "in view now" experiences; the ratio of
  sums (``sum |e_t| / sum gt_t``) would instead be dominated by the most crowded frames. The
  ``max(gt_t, 1)`` keeps frames with nobody in them defined: each phantom person shown there
  counts as an error of 1 (100 %);
* ``Count-bias = mean_t (pred_t - gt_t)``: signed, positive when the tracker shows too many.

Over a set of sequences the headline is pooled over all frames of all sequences (each frame
weighs the same, so a long sequence weighs more); the mean of the per-sequence means is
reported beside it (``-seq`` keys), each sequence weighing the same.

**How many different people were there?** The unique count's error is the paper's: ``IDs -
GT_IDs`` per sequence (Tr-MAE is the mean of its absolute value). :func:`explain_counts` splits it
into causes (:class:`CountBreakdown`). It starts from CLEAR's per-frame matching at the paper's
threshold (:func:`crowdtrack.metrics.clear.clear_matching`: 20 x 20 px boxes, any overlap,
IoU > 0, with TrackEval's continuation bonus), the matching behind MOTA and ID-SW. At that
threshold a continuing match is kept even when the boxes no longer overlap: an id that once
takes over a person stays matched to them for as long as both are in view, and the breakdown
reads it so too.

1. *Who counts whom.* ``c(k, g)`` is the number of frames in which CLEAR matches predicted id k
   to ground-truth id g, ``n(k)`` and ``n(g)`` the rows of each. A pair can count a person when
   one of the two spends at least half its life matched to the other,
   ``2 c(k, g) >= min(n(k), n(g))``: a track that followed a person for most of the person's
   time in view counts them, even if it lived on afterwards; a false track that crossed a person
   for a few frames does not. The eligible pairs are taken longest first (most frames, then the
   earliest first match), each id and each person at most once: each taken pair is one person
   **counted** by one id.
2. *Why the other ids exist.* In its frame, each predicted row is

   * *shared* when it sits on a person together with another id: it is unmatched and within
     ``duplicate_radius_px`` (Euclidean, box centres; default 10 px, half a box side: two 20 px
     boxes that close overlap by IoU >= 1/3) of a person CLEAR matches to another id, or it is
     matched and such a row of another id sits on its person;
   * *own* when it is matched and no other id sits on its person;
   * *alone* otherwise (no tracked person within the radius).

   An id that counts no one is classified by the plurality of its rows (ties: own, then
   shared): a **fragment** (mostly own: an extra id over frames of people, e.g. a person's
   track broken in two; the parts never overlap in matched frames, since CLEAR matches a person
   to one row per frame), a **duplicate** (mostly shared: two ids on one person at once), or a
   **false track** (mostly alone: it follows no one; every id never matched and never near a
   tracked person is one).
3. *Why the other people were not counted.* A person no pair counts is **merged** when CLEAR
   matches them in at least half their frames (they were tracked, but by ids that count
   someone else, e.g. one id carried over two people by an identity switch, or by ids that
   count no one); otherwise they were never confirmed: **brief** when annotated in fewer than
   ``brief_frames`` frames (default 25, the confirmation of the ``crowdtrack`` preset: an
   online tracker cannot count them), else **missed**.

The parts add up exactly, per sequence and pooled::

    IDs    = counted + fragments + duplicates + false_tracks
    GT_IDs = counted + merged + brief + missed
    IDs - GT_IDs = (fragments + duplicates + false_tracks) - (merged + brief + missed)

so each cause's share of the count error can be read off, and each tracker change judged on the
cause it targets. Every threshold above is a stated choice, not a fitted one.

Both are computed with every evaluation (:func:`crowdtrack.metrics.evaluate.evaluate_sequence`
puts them in ``SequenceResult.counts`` and ``.breakdown``; they reuse its pair search and CLEAR
matching and cost about 4 % of its time); ``crowdtrack eval`` prints the count table under the
paper's, and the breakdown with ``--explain``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from crowdtrack.metrics._data import SequenceData
from crowdtrack.metrics.clear import clear_matching
from crowdtrack.metrics.similarity import box_iou_pairs, point_distance_pairs
from crowdtrack.types import MotTable

#: Default threshold of the "brief" cause: fewer annotated frames than the ``crowdtrack`` preset's
#: confirmation (25 matched frames) needs.
BRIEF_FRAMES = 25
#: Default radius of the "shared" test, px: half the side of the paper's 20 x 20 px box.
DUPLICATE_RADIUS_PX = 10.0


@dataclass(frozen=True, slots=True, eq=False)
class FrameCounts:
    """People in view in every frame of one sequence (see the module docstring).

    Attributes:
        gt: (F,) int64 annotated ground-truth rows of frames 1 .. F.
        pred: (F,) int64 predicted rows of frames 1 .. F.
    """

    gt: np.ndarray
    pred: np.ndarray

    @classmethod
    def from_data(cls, data: SequenceData) -> FrameCounts:
        """Counts of a prepared sequence (its ground truth is already the annotated rows).

        Raises:
            ValueError: when a row lies outside frames 1 .. num_frames.
        """
        n = data.num_frames
        for side, frame in (("ground truth", data.gt.frame), ("predictions", data.pred.frame)):
            if len(frame) and (int(frame.min()) < 1 or int(frame.max()) > n):
                raise ValueError(f"{side}: rows outside frames 1..{n}")
        return cls(np.bincount(data.gt.frame, minlength=n + 1)[1:], np.bincount(data.pred.frame, minlength=n + 1)[1:])

    @property
    def num_frames(self) -> int:
        """F, the number of frames."""
        return len(self.gt)

    @property
    def error(self) -> np.ndarray:
        """(F,) signed error ``pred - gt``, people."""
        return self.pred - self.gt

    @property
    def relative_error(self) -> np.ndarray:
        """(F,) ``|pred - gt| / max(gt, 1)``."""
        return np.abs(self.error) / np.maximum(self.gt, 1)

    @property
    def mae(self) -> float:
        """``Count-MAE``: mean absolute error per frame, people (0 for a sequence of no frames)."""
        return float(np.abs(self.error).mean()) if self.num_frames else 0.0

    @property
    def nmae(self) -> float:
        """``Count-nMAE``: mean relative error per frame."""
        return float(self.relative_error.mean()) if self.num_frames else 0.0

    @property
    def bias(self) -> float:
        """``Count-bias``: mean signed error per frame, people (> 0: too many shown)."""
        return float(self.error.mean()) if self.num_frames else 0.0


def frame_counts(gt: MotTable, pred: MotTable, num_frames: int) -> FrameCounts:
    """People in view per frame in the ground truth (annotated rows) and in the predictions.

    Args:
        gt: ground-truth rows, frame-sorted (rows with ``int(conf) == 0`` are ignored).
        pred: predicted rows, frame-sorted.
        num_frames: the sequence's length F; every frame 1 .. F counts.

    >>> gt = MotTable.from_points(np.array([1, 1, 2]), np.array([1, 2, 1]), np.zeros((3, 2)), np.ones(3))
    >>> pr = MotTable.from_points(np.array([1, 3]), np.array([7, 7]), np.zeros((2, 2)), np.ones(2))
    >>> c = frame_counts(gt, pr, 4)
    >>> c.error.tolist(), c.mae, c.nmae
    ([-1, -1, 1, 0], 0.75, 0.625)
    """
    return FrameCounts.from_data(SequenceData.from_tables(gt, pred, num_frames))


@dataclass(frozen=True, slots=True)
class CountBreakdown:
    """The unique count of one sequence (or of several, summed), split into causes.

    See the module docstring for the definitions; the identities
    ``ids == counted + fragments + duplicates + false_tracks`` and
    ``gt_ids == counted + merged + brief + missed`` hold exactly.

    Attributes:
        gt_ids: distinct annotated ground-truth ids (GT_IDs).
        ids: distinct predicted ids (IDs).
        counted: people counted, each by one id (as many as the ids that count a person).
        fragments: ids that count no one, mostly matched with no other id on their person.
        duplicates: ids that count no one, mostly on a person together with another id.
        false_tracks: ids that count no one, mostly near no tracked person.
        merged: people not counted, though matched in at least half their frames.
        brief: people not counted, mostly unmatched, annotated in fewer than ``brief_frames`` frames.
        missed: people not counted, mostly unmatched, annotated in ``brief_frames`` frames or more.
    """

    gt_ids: int
    ids: int
    counted: int
    fragments: int
    duplicates: int
    false_tracks: int
    merged: int
    brief: int
    missed: int

    @property
    def error(self) -> int:
        """``IDs - GT_IDs``: the signed unique-count error (> 0: over-counting)."""
        return self.ids - self.gt_ids

    @property
    def excess(self) -> int:
        """Ids that count no new person: ``fragments + duplicates + false_tracks``."""
        return self.fragments + self.duplicates + self.false_tracks

    @property
    def shortfall(self) -> int:
        """People the count misses: ``merged + brief + missed``."""
        return self.merged + self.brief + self.missed

    def __add__(self, other: CountBreakdown) -> CountBreakdown:
        """Pooled breakdown of two sets of sequences (every field summed)."""
        return CountBreakdown(*(a + b for a, b in zip(self.as_tuple(), other.as_tuple(), strict=True)))

    def as_tuple(self) -> tuple[int, ...]:
        """The fields in declaration order."""
        return (self.gt_ids, self.ids, self.counted, self.fragments, self.duplicates, self.false_tracks,
                self.merged, self.brief, self.missed)

    def as_dict(self) -> dict[str, int]:
        """The fields and the signed error, keyed by name (the ``--json`` form)."""
        return {**asdict(self), "error": self.error}

    @classmethod
    def zero(cls) -> CountBreakdown:
        """The breakdown of no sequence (the neutral element of ``+``)."""
        return cls(0, 0, 0, 0, 0, 0, 0, 0, 0)


# Row states of a predicted row, in the order ties are resolved.
_OWN, _SHARED, _ALONE = 0, 1, 2


def breakdown_from_matching(data: SequenceData, match: np.ndarray, near: tuple[np.ndarray, np.ndarray],
                            brief_frames: int = BRIEF_FRAMES) -> CountBreakdown:
    """The breakdown from a CLEAR matching already made (the module docstring defines it).

    Args:
        data: the prepared sequence.
        match: (N_gt,) predicted row CLEAR matches to each ground-truth row, or -1
            (:func:`crowdtrack.metrics.clear.clear_matching`).
        near: ``(gt_row, pred_row)`` pairs of the same frame whose points lie within the
            "shared" radius ``duplicate_radius_px`` (any order).
        brief_frames: people never confirmed and annotated in fewer frames than this are "brief".
    """
    n_gt_ids, n_ids = data.num_gt_ids, data.num_pred_ids
    rows_gt = np.bincount(data.gt_id, minlength=n_gt_ids)
    counter = _count_people(data, match, rows_gt)
    counted = counter >= 0
    state = _row_states(data, match, near)
    uncounted = ~counted[data.pred_id]
    per_id = np.bincount(data.pred_id[uncounted] * 3 + state[uncounted], minlength=3 * n_ids).reshape(n_ids, 3)
    kind = np.argmax(per_id, axis=1)[~counted]  # the first maximum: own, then shared, then alone
    is_counted = np.zeros(n_gt_ids, dtype=bool)
    is_counted[counter[counted]] = True
    matched_gt = np.bincount(data.gt_id[match >= 0], minlength=n_gt_ids)
    merged = ~is_counted & (2 * matched_gt >= rows_gt)
    never = ~is_counted & ~merged
    short = rows_gt < brief_frames
    return CountBreakdown(
        gt_ids=n_gt_ids,
        ids=n_ids,
        counted=int(np.count_nonzero(counted)),
        fragments=int(np.count_nonzero(kind == _OWN)),
        duplicates=int(np.count_nonzero(kind == _SHARED)),
        false_tracks=int(np.count_nonzero(kind == _ALONE)),
        merged=int(np.count_nonzero(merged)),
        brief=int(np.count_nonzero(never & short)),
        missed=int(np.count_nonzero(never & ~short)),
    )


def _count_people(data: SequenceData, match: np.ndarray, rows_gt: np.ndarray) -> np.ndarray:
    """(n_ids,) ground-truth id each predicted id counts, or -1 (step 1 of the module docstring).

    Greedy on the eligible pairs, longest first: the order is strict where it matters (two pairs
    of one id, or of one person, never share their first matched frame), so the result does not
    depend on how either side numbers its ids.
    """
    n_gt_ids = data.num_gt_ids
    counter = np.full(data.num_pred_ids, -1, dtype=np.int64)
    rows = np.flatnonzero(match >= 0)  # ground-truth rows are frame-sorted: so is this
    if len(rows) == 0:
        return counter
    key = data.pred_id.take(match.take(rows)) * n_gt_ids + data.gt_id.take(rows)
    pair, first, frames = np.unique(key, return_index=True, return_counts=True)
    k, g = pair // n_gt_ids, pair % n_gt_ids
    rows_pred = np.bincount(data.pred_id, minlength=data.num_pred_ids)
    eligible = 2 * frames >= np.minimum(rows_pred.take(k), rows_gt.take(g))
    k, g, frames, first = k[eligible], g[eligible], frames[eligible], first[eligible]
    order = np.lexsort((first, -frames))
    k, g = k[order], g[order]
    # Ids and people with a single eligible pair cannot conflict: only the rest need the loop.
    lone = (np.bincount(k, minlength=data.num_pred_ids)[k] == 1) & (np.bincount(g, minlength=n_gt_ids)[g] == 1)
    counter[k[lone]] = g[lone]
    taken = np.zeros(n_gt_ids, dtype=bool)
    for kk, gg in zip(k[~lone].tolist(), g[~lone].tolist(), strict=True):
        if counter[kk] < 0 and not taken[gg]:
            counter[kk] = gg
            taken[gg] = True
    return counter


def _row_states(data: SequenceData, match: np.ndarray, near: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(N_pred,) state of every predicted row: own, shared or alone (step 2 of the module docstring)."""
    state = np.full(len(data.pred), _ALONE, dtype=np.int64)
    matched = match[match >= 0]
    state[matched] = _OWN
    g, k = near
    partner = match.take(g)
    # An unmatched row near a person matched to another row of its frame (so, to another id)
    # shares that person, and so does the other row.
    is_matched = np.zeros(len(data.pred), dtype=bool)
    is_matched[matched] = True
    shadow = (partner >= 0) & ~is_matched.take(k)
    state[k[shadow]] = _SHARED
    state[partner[shadow]] = _SHARED
    return state


def explain_counts(gt: MotTable, pred: MotTable, num_frames: int, *, brief_frames: int = BRIEF_FRAMES,
                   duplicate_radius_px: float = DUPLICATE_RADIUS_PX, threshold: float = 0.0) -> CountBreakdown:
    """Why the unique count of one sequence is off: its error split into causes.

    Args:
        gt: ground-truth rows, frame-sorted (rows with ``int(conf) == 0`` are ignored).
        pred: predicted rows, frame-sorted.
        num_frames: the sequence's length.
        brief_frames: people never confirmed and annotated in fewer frames than this are "brief".
        duplicate_radius_px: an unmatched predicted row this close (px) to a person matched to
            another id shares that person.
        threshold: CLEAR's IoU threshold (the paper: 0.0, any overlap).

    One false track (id 9, far from everyone) beside a perfect track (id 1):

    >>> xy = np.array([[0., 0.], [0., 0.]])
    >>> gt = MotTable.from_points(np.array([1, 2]), np.array([1, 1]), xy, np.ones(2))
    >>> pr = MotTable.from_points(np.array([1, 1, 2]), np.array([1, 9, 1]),
    ...                           np.array([[0., 0.], [500., 0.], [0., 0.]]), np.ones(3))
    >>> b = explain_counts(gt, pr, 2)
    >>> b.counted, b.false_tracks, b.error
    (1, 1, 1)
    """
    data = SequenceData.from_tables(gt, pred, num_frames)
    iou = box_iou_pairs(data.gt.frame, data.gt.box, data.pred.frame, data.pred.box)
    match = clear_matching(data, iou, threshold)[0]
    g, k, _ = point_distance_pairs(data.gt.frame, data.gt.xy, data.pred.frame, data.pred.xy, duplicate_radius_px)
    return breakdown_from_matching(data, match, (g, k), brief_frames)


__all__ = ["BRIEF_FRAMES", "DUPLICATE_RADIUS_PX", "CountBreakdown", "FrameCounts", "breakdown_from_matching",
           "explain_counts", "frame_counts"]
