"""CLEAR MOT metrics (MOTA, MOTP, ID switches, fragmentations, MT/PT/ML) as TrackEval computes them.

TrackEval's CLEAR matching is sequential: in each frame a pair that continues the previous
frame's match gets a bonus of 1000, so frame t's assignment depends on frame t-1's. The loop over
frames stays, but each frame costs a few array operations: the bonus forces every continuation
into the matching (see ``_sequential_matching``), so only the few rows and predictions left free
need solving.

With the paper's ``THRESHOLD 0.0`` a continuing pair keeps its bonus even when its boxes no longer
overlap (``docs/evaluation.md``, "ID-SW").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdtrack.metrics._assign import max_score_matching
from crowdtrack.metrics._data import SequenceData
from crowdtrack.metrics.similarity import EPS, PairSet

#: Bonus TrackEval adds to a pair that continues the previous frame's match.
CONTINUATION_BONUS = 1000.0


def _tie_key(sim: np.ndarray, score: np.ndarray, small_frame: bool) -> np.ndarray:
    """What must repeat for two CLEAR assignments of a frame to score the same.

    A score is ``1000 * bonus + IoU``. Two assignments of a component tie only with the same
    number of bonuses and the same IoU sum (IoU sums stay below 1000 in frames of fewer than 1000
    rows), so a repeated non-zero IoU is the sign of a possible tie. The pairs of zero IoU
    (continuations that no longer overlap) all score exactly 1000 but cannot be exchanged for one
    another: each row has one continuation and each prediction continues one row. They get keys
    that never repeat. In frames of 1000 people or more the scores themselves are the keys.
    """
    if not small_frame:
        return score
    return np.where(sim > 0, sim, -1.0 - np.arange(len(sim)))


@dataclass(frozen=True, slots=True)
class ClearResult:
    """CLEAR counts of one sequence (or summed over sequences) and the scores derived from them."""

    TP: int
    FN: int
    FP: int
    IDSW: int
    MT: int
    PT: int
    ML: int
    Frag: int
    MOTP_sum: float

    @property
    def MOTA(self) -> float:
        """``(TP - FP - IDSW) / max(1, TP + FN)``."""
        return (self.TP - self.FP - self.IDSW) / max(1.0, self.TP + self.FN)

    @property
    def MOTP(self) -> float:
        """Mean similarity of the matched pairs."""
        return self.MOTP_sum / max(1.0, self.TP)

    @property
    def recall(self) -> float:
        """``TP / max(1, TP + FN)`` (TrackEval's ``CLR_Re``)."""
        return self.TP / max(1.0, self.TP + self.FN)

    @property
    def precision(self) -> float:
        """``TP / max(1, TP + FP)`` (TrackEval's ``CLR_Pr``)."""
        return self.TP / max(1.0, self.TP + self.FP)


def compute_clear(data: SequenceData, pairs: PairSet, threshold: float = 0.0) -> ClearResult:
    """CLEAR metrics of one sequence.

    Args:
        data: the prepared sequence.
        pairs: same-frame pairs with similarity > 0 (IoU for the paper's protocol).
        threshold: TrackEval's ``THRESHOLD`` (the paper: 0.0).

    >>> from crowdtrack.types import MotTable
    >>> from crowdtrack.metrics.similarity import box_iou_pairs
    >>> gt = MotTable.from_points(np.array([1, 2]), np.array([1, 1]), np.array([[5., 5.], [6., 5.]]), np.ones(2))
    >>> pr = MotTable.from_points(np.array([1, 2]), np.array([1, 2]), np.array([[5., 5.], [6., 5.]]), np.ones(2))
    >>> r = compute_clear(SequenceData.from_tables(gt, pr, 2), box_iou_pairs(gt.frame, gt.box, pr.frame, pr.box))
    >>> r.TP, r.IDSW, r.MOTA
    (2, 1, 0.5)
    """
    n_gt, n_pred = len(data.gt), len(data.pred)
    if n_pred == 0:  # ref: trackeval/metrics/clear.py:42-50
        return ClearResult(0, n_gt, 0, 0, 0, 0, data.num_gt_ids, 0, 0.0)
    if n_gt == 0:
        return ClearResult(0, 0, n_pred, 0, 0, 0, 0, 0, 0.0)
    return clear_from_matching(data, *clear_matching(data, pairs, threshold))


def clear_matching(data: SequenceData, pairs: PairSet, threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """CLEAR's per-frame matching: ``(match, match_sim)``, each (N_gt,).

    ``match[i]`` is the predicted row matched to ground-truth row i (-1: none) and
    ``match_sim[i]`` its similarity (0 for a continuation that no longer overlaps, and for an
    unmatched row). The count diagnostic (:mod:`crowdtrack.metrics.counting`) builds on it.

    >>> from crowdtrack.types import MotTable
    >>> from crowdtrack.metrics.similarity import box_iou_pairs
    >>> gt = MotTable.from_points(np.array([1]), np.array([1]), np.array([[5., 5.]]), np.ones(1))
    >>> pr = MotTable.from_points(np.array([1, 1]), np.array([1, 2]), np.array([[40., 5.], [6., 5.]]), np.ones(2))
    >>> clear_matching(SequenceData.from_tables(gt, pr, 1), box_iou_pairs(gt.frame, gt.box, pr.frame, pr.box))[0]
    array([1])
    """
    if len(data.pred) == 0 or len(data.gt) == 0:
        return np.full(len(data.gt), -1, dtype=np.int64), np.zeros(len(data.gt))
    keep = pairs.sim >= threshold - EPS
    if not keep.all():
        pairs = pairs.take(keep)
    return _sequential_matching(data, pairs, threshold <= EPS)


def clear_from_matching(data: SequenceData, match: np.ndarray, match_sim: np.ndarray) -> ClearResult:
    """CLEAR metrics from a matching made by :func:`clear_matching` (both sides non-empty)."""
    return _count(data, match, match_sim)


def _sequential_matching(data: SequenceData, base: PairSet, zero_continuation: bool) -> tuple[np.ndarray, np.ndarray]:
    """Matched predicted row (or -1) and similarity of every ground-truth row, frame after frame.

    TrackEval's score is ``1000 * continues + similarity``. The continuing pairs of a frame form a
    matching, so while a frame has fewer than 1000 ground-truth rows an assignment that drops one
    of them loses 1000 and can gain less than 1000: every continuation is matched (forced), and
    only the rows and predictions left free need an assignment, by similarity alone. That residual
    problem is usually empty or tiny. A frame whose residual repeats a similarity (the optimum may
    not be unique, and TrackEval's choice then depends on its whole matrix) or that holds 1000
    rows or more is solved whole, as TrackEval does.
    """
    gt_start, pred_start = data.frame_bounds()
    g_all, k_all, s_all = base.gt_row, base.pred_row, base.sim
    pair_start = np.searchsorted(data.gt.frame[g_all], np.arange(data.num_frames + 2))  # pairs sorted by gt row
    n_gt_rows = np.diff(gt_start)
    present = (n_gt_rows > 0) & (np.diff(pred_start) > 0)
    present[0] = False
    gt_id, pred_id = data.gt_id, data.pred_id
    match = np.full(len(data.gt), -1)
    taken = np.zeros(len(data.pred), dtype=bool)
    partner = np.full(data.num_gt_ids, -1)  # predicted id matched to each gt id in the previous processed frame
    slot = np.full(data.num_pred_ids + 1, -1)  # predicted row of each id in the current frame; slot[-1] stays -1
    previous = np.zeros(0, np.int64)
    for t in np.flatnonzero(present).tolist():
        g0, g1 = gt_start[t], gt_start[t + 1]
        k0, k1 = pred_start[t], pred_start[t + 1]
        pairs = slice(pair_start[t], pair_start[t + 1])
        ids_k = pred_id[k0:k1]
        slot[ids_k] = np.arange(k0, k1)
        cont = slot[partner[gt_id[g0:g1]]]  # continuing predicted row of each row of the frame, or -1
        slot[ids_k] = -1
        g, k, sim = g_all[pairs], k_all[pairs], s_all[pairs]
        if not zero_continuation:  # above THRESHOLD 0 a continuation needs an admissible pair
            on_pair = cont[g - g0] == k
            cont = np.full(g1 - g0, -1)
            cont[g[on_pair] - g0] = k[on_pair]
        match[g0:g1] = cont
        taken[cont[cont >= 0]] = True
        free = (match[g] < 0) & ~taken[k]
        if n_gt_rows[t] >= CONTINUATION_BONUS or (free.any() and _repeats(sim[free])):
            _solve_whole_frame(data, base, t, cont, gt_start, pair_start, match, taken)
        elif free.any():
            _solve_residual(g[free], k[free], sim[free], match, taken)
        matched = g0 + np.flatnonzero(match[g0:g1] >= 0)
        partner[previous] = -1
        previous = gt_id[matched]
        partner[previous] = pred_id[match[matched]]
    return match, _matched_similarity(base, match, len(data.pred))


def _repeats(values: np.ndarray) -> bool:
    """Whether two of the values are equal."""
    if len(values) < 32:  # the usual case: a handful of values, cheaper in Python than in numpy
        as_list = values.tolist()
        return len(set(as_list)) < len(as_list)
    s = np.sort(values)
    return bool(np.any(s[1:] == s[:-1]))


def _solve_residual(g: np.ndarray, k: np.ndarray, s: np.ndarray, match: np.ndarray, taken: np.ndarray) -> None:
    """Maximum-similarity assignment of the free pairs of a frame (distinct similarities: a unique optimum).

    There are usually a handful of pairs, so the matrix is laid out with Python sets, which
    costs less than numpy's calls at that size.
    """
    rows, cols = g.tolist(), k.tolist()
    row_of = {v: i for i, v in enumerate(sorted(set(rows)))}
    col_of = {v: i for i, v in enumerate(sorted(set(cols)))}
    if len(row_of) == len(rows) and len(col_of) == len(cols):  # no shared row or column: all are matched
        chosen = np.arange(len(rows))
    else:
        r = [row_of[v] for v in rows]
        c = [col_of[v] for v in cols]
        cost = np.zeros((len(row_of), len(col_of)))
        cost[r, c] = -s
        at = np.full(cost.shape, -1)
        at[r, c] = np.arange(len(rows))
        chosen = at[linear_sum_assignment(cost)]
        chosen = chosen[chosen >= 0]
    match[g[chosen]] = k[chosen]
    taken[k[chosen]] = True


def _solve_whole_frame(data: SequenceData, base: PairSet, t: int, cont: np.ndarray, gt_start: np.ndarray,
                       pair_start: np.ndarray, match: np.ndarray, taken: np.ndarray) -> None:
    """One frame on TrackEval's full score, continuation bonuses included."""
    g0, g1 = gt_start[t], gt_start[t + 1]
    e = np.arange(pair_start[t], pair_start[t + 1])
    g, k, s = base.gt_row[e], base.pred_row[e], base.sim[e]
    bonus = cont[g - g0] == k
    extra = np.flatnonzero(cont >= 0)  # continuations that are not admissible pairs (THRESHOLD 0 only)
    extra = extra[~np.isin(extra, g[bonus] - g0)]
    g = np.concatenate([g, g0 + extra])
    k = np.concatenate([k, cont[extra]])
    s = np.concatenate([s, np.zeros(len(extra))])
    score = CONTINUATION_BONUS * np.concatenate([bonus, np.ones(len(extra), dtype=bool)]) + s
    # ref: trackeval/metrics/clear.py:70-76
    small = g1 - g0 < CONTINUATION_BONUS
    chosen = max_score_matching(g, k, score, data.gt.frame, data.pred.frame, tie_key=_tie_key(s, score, small))
    chosen &= score > 0 + EPS
    taken[cont[cont >= 0]] = False
    match[g0:g1] = -1
    match[g[chosen]] = k[chosen]
    taken[k[chosen]] = True


def _matched_similarity(base: PairSet, match: np.ndarray, n_pred: int) -> np.ndarray:
    """Similarity of every row's matched pair (0 for a continuation that is not an admissible pair)."""
    rows = np.flatnonzero(match >= 0)
    key = base.gt_row * max(1, n_pred) + base.pred_row  # sorted: pairs are sorted by (gt row, pred row)
    sim = np.zeros(len(match))
    if len(key):
        q = rows * max(1, n_pred) + match[rows]
        pos = np.minimum(np.searchsorted(key, q), len(key) - 1)
        sim[rows] = np.where(key[pos] == q, base.sim[pos], 0.0)
    return sim


def _count(data: SequenceData, match: np.ndarray, match_sim: np.ndarray) -> ClearResult:
    """Counts from the final matching. # ref: trackeval/metrics/clear.py:78-110"""
    gt_start, pred_start = data.frame_bounds()
    present = (np.diff(gt_start)[1:] > 0) & (np.diff(pred_start)[1:] > 0)
    step_of_frame = np.zeros(data.num_frames + 1, dtype=np.int64)
    step_of_frame[1:] = np.cumsum(present)  # index among frames with both gt and predictions
    rows = np.flatnonzero(match >= 0)
    gid, kid = data.gt_id[rows], data.pred_id[match[rows]]
    step = step_of_frame[data.gt.frame[rows]]
    order = np.lexsort((step, gid))
    gid, kid, step = gid[order], kid[order], step[order]
    same_gt = np.zeros(len(gid), dtype=bool)
    same_gt[1:] = gid[1:] == gid[:-1]
    idsw = int(np.count_nonzero(same_gt[1:] & (kid[1:] != kid[:-1])))
    run_start = ~same_gt
    run_start[1:] |= step[1:] != step[:-1] + 1
    starts = np.bincount(gid[run_start], minlength=data.num_gt_ids)
    frag = int(np.sum(starts[starts > 0] - 1))

    gt_count = np.bincount(data.gt_id, minlength=data.num_gt_ids)
    matched_count = np.bincount(gid, minlength=data.num_gt_ids)
    has = gt_count > 0
    ratio = matched_count[has] / gt_count[has]
    mt = int(np.sum(ratio > 0.8))
    pt = int(np.sum(ratio >= 0.2)) - mt
    tp = len(rows)
    return ClearResult(
        TP=tp,
        FN=len(data.gt) - tp,
        FP=len(data.pred) - tp,
        IDSW=idsw,
        MT=mt,
        PT=pt,
        ML=data.num_gt_ids - mt - pt,
        Frag=frag,
        MOTP_sum=float(match_sim[rows].sum()),
    )
