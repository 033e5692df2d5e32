"""CLEAR MOT metrics (MOTA, MOTP, ID switches, fragmentations, MT/PT/ML) as TrackEval computes them.

TrackEval's CLEAR matching is sequential: in each frame a pair that continues the previous
frame's match gets a bonus of 1000, so frame t's assignment depends on frame t-1's. Instead of
a Python loop over frames, the assignment is found as a fixed point: solve every frame with the
bonuses implied by the current solution of its predecessor, and re-solve only the frames whose
bonuses changed, until none does. The first frame needs no bonus, so after n rounds the first
n frames are final; a fixed point therefore is exactly the sequential result, and in practice
it is reached after a few rounds that touch only a handful of frames.

With the paper's ``THRESHOLD 0.0`` a continuing pair keeps its bonus even when its boxes no longer
overlap (``metrics.md`` section 4); such pairs are added to the graph explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdtrack._arrays import concat_ranges, unique_ints
from crowdtrack.metrics.assign import (
    PairGraph,
    max_score_matching,
    repeated_value_groups,
)
from crowdtrack.metrics.data import SequenceData
from crowdtrack.metrics.similarity import EPS, PairSet

#: Bonus TrackEval adds to a pair that continues the previous frame's match.
CONTINUATION_BONUS = 1000.0


def _tie_key(sim: np.ndarray, score: np.ndarray, index: _EdgeIndex) -> np.ndarray:
    """What must repeat for two CLEAR assignments to score the same.

    A score is ``1000 * bonus + IoU``. Two assignments of a component tie only with the same
    number of bonuses and the same IoU sum (IoU sums stay below 1000 for components of fewer
    than 1000 rows), so a repeated non-zero IoU is the sign of a possible tie. The pairs of zero
    IoU (continuations that no longer overlap) all score exactly 1000 but cannot be exchanged for
    one another: each row has one continuation and each prediction continues one row. They get
    keys that never repeat. In frames of 1000 people or more the scores themselves are the keys.
    """
    if not index.small_frames:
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


def compute_clear(data: SequenceData, pairs: PairSet, threshold: float = 0.0,
                  graph: PairGraph | None = None) -> ClearResult:
    """CLEAR metrics of one sequence.

    Args:
        data: the prepared sequence.
        pairs: same-frame pairs with similarity > 0 (IoU for the paper's protocol).
        threshold: TrackEval's ``THRESHOLD`` (the paper: 0.0).
        graph: ``PairGraph.build`` of ``pairs``, when the caller has it (shared with HOTA).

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
    keep = pairs.sim >= threshold - EPS
    if not keep.all():
        pairs, graph = pairs.take(keep), None
    match, match_sim = _sequential_matching(data, pairs, threshold <= EPS, graph)
    return _count(data, match, match_sim)


class _RowLookup:
    """Row of (frame, id) in a frame-sorted table, vectorised."""

    def __init__(self, frame: np.ndarray, ids: np.ndarray, num_ids: int) -> None:
        self.num_ids = max(1, num_ids)
        key = frame * self.num_ids + ids
        self.order = np.argsort(key, kind="stable")
        self.keys = key[self.order]

    def __call__(self, frame: np.ndarray, ids: np.ndarray) -> np.ndarray:
        q = frame * self.num_ids + ids
        pos = np.minimum(np.searchsorted(self.keys, q), len(self.keys) - 1)
        return np.where(self.keys[pos] == q, self.order[pos], -1)


class _EdgeIndex:
    """Base pairs of a sequence grouped by connected component and by frame, for partial re-solves."""

    def __init__(self, data: SequenceData, base: PairSet, graph: PairGraph | None = None) -> None:
        self.base = base
        g, k, s = base.gt_row, base.pred_row, base.sim
        self.n_pred = max(1, len(data.pred))
        self.key = g * self.n_pred + k  # sorted: pairs are sorted by (gt row, pred row)
        self.graph = PairGraph.build(g, k) if graph is None else graph
        self.comp = self.graph.comp
        n_comp = self.graph.n_comp
        self.by_comp = self.graph.order
        self.comp_start = self.graph.start
        self.n_comp = n_comp
        self.n_gt = len(data.gt)
        self.comp_of_row = np.full(len(data.gt), -1)
        self.comp_of_row[g] = self.comp
        self.comp_of_pred = np.full(len(data.pred), -1)
        self.comp_of_pred[k] = self.comp
        self.frame_start = np.searchsorted(data.gt.frame[g], np.arange(data.num_frames + 2))
        self.small_frames = len(data.gt) == 0 or int(np.bincount(data.gt.frame).max()) < CONTINUATION_BONUS
        # Each component's pairs as a small matrix: local row / column of every pair (by_comp order).
        self.local_row, self.local_col = self.graph.local_row[self.by_comp], self.graph.local_col[self.by_comp]
        self.n_rows, self.n_cols = self.graph.n_rows, self.graph.n_cols
        # ... and those matrices themselves, flat: minus the IoU per cell, and the pair in each cell.
        self.cell_start = np.concatenate([[0], np.cumsum(self.n_rows * self.n_cols)])
        comp_sorted = self.comp[self.by_comp]
        self.cell_of_pair = self.local_row * self.n_cols[comp_sorted] + self.local_col  # within its component
        flat = self.cell_start[comp_sorted] + self.cell_of_pair
        self.neg_sim_cells = np.zeros(int(self.cell_start[-1]))
        self.neg_sim_cells[flat] = -s[self.by_comp]
        self.pair_of_cell = np.full(int(self.cell_start[-1]), -1, dtype=np.int64)
        self.pair_of_cell[flat] = np.arange(len(flat)) - np.repeat(self.comp_start[:-1], np.diff(self.comp_start))
        # Frames where an assignment tie is possible are always solved whole (see assign.py).
        tied = repeated_value_groups(self.comp, s, n_comp)
        self.tie_frame = np.zeros(data.num_frames + 2, dtype=bool)
        self.tie_frame[data.gt.frame[g[tied[self.comp]]]] = True

    def is_pair(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Whether each (gt row, pred row) is a base pair."""
        if len(self.key) == 0:
            return np.zeros(len(rows), dtype=bool)
        q = rows * self.n_pred + cols
        pos = np.minimum(np.searchsorted(self.key, q), len(self.key) - 1)
        return self.key[pos] == q

    def row_node(self, rows: np.ndarray) -> np.ndarray:
        """Graph node of ground-truth rows: their component, or a node of their own."""
        comp = self.comp_of_row[rows]
        return np.where(comp >= 0, comp, self.n_comp + rows)

    def pred_node(self, preds: np.ndarray) -> np.ndarray:
        """Graph node of predicted rows: their component, or a node of their own."""
        comp = self.comp_of_pred[preds]
        return np.where(comp >= 0, comp, self.n_comp + self.n_gt + preds)

    def edges(self, comps: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Pair indices of the given components and whole frames (each pair once)."""
        by_comp = self.by_comp[concat_ranges(self.comp_start[comps], self.comp_start[comps + 1])]
        by_frame = concat_ranges(self.frame_start[frames], self.frame_start[frames + 1])
        return unique_ints(np.concatenate([by_comp, by_frame]))


def _sequential_matching(data: SequenceData, base: PairSet, zero_continuation: bool,
                         graph: PairGraph | None) -> tuple[np.ndarray, np.ndarray]:
    """Matched predicted row (or -1) and similarity of every ground-truth row.

    Two batched solves give a near-final answer: one without bonuses, one with the bonuses that
    answer implies. A pass over the frames in order then recomputes each frame's bonuses from the
    final answer of its predecessor and re-solves only the groups whose bonuses differ.
    """
    gt_start, pred_start = data.frame_bounds()
    present = np.zeros(data.num_frames + 1, dtype=bool)
    present[1:] = (np.diff(gt_start)[1:] > 0) & (np.diff(pred_start)[1:] > 0)
    processed = np.flatnonzero(present)
    index = _EdgeIndex(data, base, graph)
    continuation = _Continuation(data, processed, zero_continuation, index)
    n_gt = len(data.gt)
    cont = np.full(n_gt, -1)  # predicted row that continues each ground-truth row's previous match
    match = np.full(n_gt, -1)
    match_sim = np.zeros(n_gt)
    all_comps = np.arange(index.n_comp)
    no_frames = np.zeros(0, np.int64)
    _solve(index, all_comps, no_frames, cont, zero_continuation, data, gt_start, match, match_sim)
    cont = continuation.all_rows(match)
    extra_frames = continuation.frames_with_extra(cont, np.arange(n_gt))
    # Bonuses that fall on pairs the first solve matched keep its (unique) optimum optimal: only
    # components with a bonus elsewhere, frames with non-overlapping continuations and frames
    # where ties are possible need the second solve.
    upset = np.flatnonzero((cont >= 0) & (match != cont))
    comps = unique_ints(index.comp_of_row[upset][index.comp_of_row[upset] >= 0])
    tie_frames = np.flatnonzero(index.tie_frame)
    _solve(index, comps, unique_ints(np.concatenate([extra_frames, tie_frames])), cont, zero_continuation, data,
           gt_start, match, match_sim)
    tie_seen = np.zeros(data.num_frames + 2, dtype=bool)  # frames whose optimum may not be unique
    tie_seen[extra_frames] = True
    for prev, t in zip(processed[:-1].tolist(), processed[1:].tolist(), strict=True):
        rows_t = np.arange(gt_start[t], gt_start[t + 1])
        new = continuation.frame_rows(match, prev, t, rows_t)
        changed = new != cont[rows_t]
        if not changed.any():
            continue
        diff, old, gained = rows_t[changed], cont[rows_t[changed]], new[changed]
        cont[rows_t] = new
        if not (tie_seen[t] or index.tie_frame[t]):
            # A bonus gained by a matched pair or lost by an unmatched one keeps a unique optimum
            # optimal: only the groups of the other rows need a new solve.
            upset = ((gained >= 0) & (match[diff] != gained)) | ((old >= 0) & (match[diff] == old))
            if not upset.any():
                continue
            diff, old = diff[upset], old[upset]
        if index.tie_frame[t] or not _solve_frame_part(index, rows_t, diff, old, cont, zero_continuation, match,
                                                       match_sim):
            tie_seen[t] = True
            _solve(index, no_frames, np.array([t]), cont, zero_continuation, data, gt_start, match, match_sim)
    return match, match_sim


def _solve_frame_part(index: _EdgeIndex, rows_t: np.ndarray, diff: np.ndarray, old: np.ndarray, cont: np.ndarray,
                      zero_continuation: bool, match: np.ndarray, match_sim: np.ndarray) -> bool:
    """Re-solve, in one frame, the groups that hold a row whose continuation changed.

    A group is a connected component of the frame's pairs, joined to others by the frame's
    continuations that no longer overlap. The groups of the rows in ``diff`` and of their old and
    new continuing predictions are re-solved, each on its own small matrix. Returns False,
    changing nothing, when a group may hold a tie: the caller then solves the whole frame as
    TrackEval does.
    """
    extra = np.zeros(0, np.int64)
    if zero_continuation:
        extra = rows_t[cont[rows_t] >= 0]
        extra = extra[~index.is_pair(extra, cont[extra])]
    extra_node = index.row_node(extra)
    root = _join(extra_node, index.pred_node(cont[extra]))
    new = cont[diff]
    seeds = np.concatenate([index.row_node(diff), index.pred_node(old[old >= 0]), index.pred_node(new[new >= 0])])
    groups: dict[int, set[int]] = {}
    for n in seeds.tolist():
        r = root.get(n, n)
        groups[r] = {r}
    for node, r in root.items():
        if r in groups:
            groups[r].add(node)
    extra_root = _lookup(root, extra_node)
    solutions = []
    for r, members in groups.items():
        nodes = np.fromiter(members, dtype=np.int64, count=len(members))
        solution = _solve_group(index, nodes, extra[extra_root == r], cont)
        if solution is None:
            return False
        solutions.append(solution)
    for rows, matched_rows, matched_cols, sims in solutions:
        match[rows] = -1
        match_sim[rows] = 0.0
        match[matched_rows] = matched_cols
        match_sim[matched_rows] = sims
    return True


def _solve_group(index: _EdgeIndex, nodes: np.ndarray, extras: np.ndarray, cont: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """One group on its small matrix, with the current bonuses (None on a possible tie).

    Returns the group's ground-truth rows, and the matched rows, predictions and IoUs.
    """
    comps = nodes[nodes < index.n_comp]
    lone = nodes[(nodes >= index.n_comp) & (nodes < index.n_comp + index.n_gt)] - index.n_comp
    if len(comps) == 1 and len(extras) == 0 and index.small_frames:
        return _solve_component(index, int(comps[0]), cont)
    e = index.by_comp[concat_ranges(index.comp_start[comps], index.comp_start[comps + 1])]
    g = np.concatenate([index.base.gt_row[e], extras])
    k = np.concatenate([index.base.pred_row[e], cont[extras]])
    s = np.concatenate([index.base.sim[e], np.zeros(len(extras))])
    rows = np.concatenate([g, lone])
    if len(g) == 0:
        return rows, g, k, s
    _, r = np.unique(g, return_inverse=True)
    _, c = np.unique(k, return_inverse=True)
    shape = (int(r.max()) + 1, int(c.max()) + 1)
    score = CONTINUATION_BONUS * (cont[g] == k) + s
    if len(np.unique(_tie_key(s, score, index))) < len(s):
        return None
    dense = np.zeros(shape)
    dense[r, c] = score
    at = np.full(shape, -1)
    at[r, c] = np.arange(len(g))
    rr, cc = linear_sum_assignment(-dense)
    chosen = at[rr, cc]
    chosen = chosen[chosen >= 0]
    chosen = chosen[score[chosen] > 0 + EPS]
    return rows, g[chosen], k[chosen], s[chosen]


def _solve_component(index: _EdgeIndex, comp: int, cont: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One component on its precomputed matrix, with the current bonuses.

    Its IoUs are distinct (frames where they are not are solved whole), so its optimum is unique.
    """
    lo, hi = index.comp_start[comp], index.comp_start[comp + 1]
    e = index.by_comp[lo:hi]
    g, k = index.base.gt_row[e], index.base.pred_row[e]
    shape = (int(index.n_rows[comp]), int(index.n_cols[comp]))
    cells = slice(index.cell_start[comp], index.cell_start[comp] + shape[0] * shape[1])
    cost = index.neg_sim_cells[cells].copy()
    bonus = cont[g] == k
    cost[index.cell_of_pair[lo:hi][bonus]] -= CONTINUATION_BONUS
    rr, cc = linear_sum_assignment(cost.reshape(shape))
    chosen = index.pair_of_cell[cells].reshape(shape)[rr, cc]
    chosen = chosen[chosen >= 0]
    chosen = chosen[-cost[index.cell_of_pair[lo:hi][chosen]] > 0 + EPS]
    return g, g[chosen], k[chosen], index.base.sim[e[chosen]]


def _lookup(root: dict[int, int], nodes: np.ndarray) -> np.ndarray:
    """``root.get(n, n)`` for every node, vectorised."""
    if not root:
        return nodes
    keys = np.fromiter(root.keys(), dtype=np.int64, count=len(root))
    values = np.fromiter(root.values(), dtype=np.int64, count=len(root))
    order = np.argsort(keys)
    keys, values = keys[order], values[order]
    pos = np.minimum(np.searchsorted(keys, nodes), len(keys) - 1)
    return np.where(keys[pos] == nodes, values[pos], nodes)


def _join(a: np.ndarray, b: np.ndarray) -> dict[int, int]:
    """Union-find over the few edges (a[i], b[i]): the root of every node they touch."""
    parent: dict[int, int] = {}

    def find(node: int) -> int:
        while parent.get(node, node) != node:
            node = parent[node]
        return node

    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        parent[find(x)] = find(y)
    return {n: find(n) for n in parent}


class _Continuation:
    """Which predicted row continues each ground-truth row's match of the previous processed frame."""

    def __init__(self, data: SequenceData, processed: np.ndarray, zero_continuation: bool, index: _EdgeIndex) -> None:
        self.data = data
        self.next_processed = np.full(data.num_frames + 1, -1)
        self.next_processed[processed[:-1]] = processed[1:]
        self.gt_lookup = _RowLookup(data.gt.frame, data.gt_id, data.num_gt_ids)
        self.pred_lookup = _RowLookup(data.pred.frame, data.pred_id, data.num_pred_ids)
        self.zero_continuation = zero_continuation
        self.index = index

    def _carry(self, match: np.ndarray, rows: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows, target = rows[match[rows] >= 0], target[match[rows] >= 0]
        g_next = self.gt_lookup(target, self.data.gt_id[rows])
        k_next = self.pred_lookup(target, self.data.pred_id[match[rows]])
        ok = (g_next >= 0) & (k_next >= 0)
        return g_next[ok], k_next[ok]

    def all_rows(self, match: np.ndarray) -> np.ndarray:
        """Continuations of every row implied by ``match``."""
        rows = np.arange(len(match))
        target = self.next_processed[self.data.gt.frame]
        g_next, k_next = self._carry(match, rows[target >= 0], target[target >= 0])
        cont = np.full(len(match), -1)
        cont[g_next] = k_next
        return cont

    def frame_rows(self, match: np.ndarray, prev: int, frame: int, rows_t: np.ndarray) -> np.ndarray:
        """Continuations of the rows of ``frame`` from the matches of frame ``prev``."""
        g0, g1 = np.searchsorted(self.data.gt.frame, [prev, prev + 1])
        rows = np.arange(g0, g1)
        g_next, k_next = self._carry(match, rows, np.full(len(rows), frame))
        new = np.full(len(rows_t), -1)
        new[g_next - rows_t[0]] = k_next
        return new

    def frames_with_extra(self, cont: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Frames among ``rows`` where a continuation is not an overlapping pair (THRESHOLD 0 only)."""
        if not self.zero_continuation:
            return np.zeros(0, np.int64)
        rows = rows[cont[rows] >= 0]
        outside = ~self.index.is_pair(rows, cont[rows])
        return np.unique(self.data.gt.frame[rows[outside]])


def _solve(index: _EdgeIndex, comps: np.ndarray, frames: np.ndarray, cont: np.ndarray, zero_continuation: bool,
           data: SequenceData, gt_start: np.ndarray, match: np.ndarray, match_sim: np.ndarray) -> None:
    """Re-solve some components and whole frames in place."""
    edges = index.edges(comps, frames)
    g, k, s = index.base.gt_row[edges], index.base.pred_row[edges], index.base.sim[edges]
    bonus = cont[g] == k
    frame_rows = concat_ranges(gt_start[frames], gt_start[frames + 1])
    if zero_continuation and len(frame_rows):
        c = cont[frame_rows]
        extra = frame_rows[(c >= 0) & ~index.is_pair(frame_rows, np.maximum(c, 0))]
        g = np.concatenate([g, extra])
        k = np.concatenate([k, cont[extra]])
        s = np.concatenate([s, np.zeros(len(extra))])
        bonus = np.concatenate([bonus, np.ones(len(extra), dtype=bool)])
    score = CONTINUATION_BONUS * bonus + s  # ref: trackeval/metrics/clear.py:70-72
    graph = index.graph if len(g) == len(edges) == len(index.base) else None  # all pairs, no extra
    chosen = max_score_matching(g, k, score, data.gt.frame, data.pred.frame, tie_key=_tie_key(s, score, index),
                                graph=graph)
    chosen &= score > 0 + EPS  # ref: trackeval/metrics/clear.py:76
    rows = unique_ints(np.concatenate([g, frame_rows]))
    match[rows] = -1
    match[g[chosen]] = k[chosen]
    match_sim[rows] = 0.0
    match_sim[g[chosen]] = s[chosen]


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
