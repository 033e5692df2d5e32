"""Gated minimum-distance assignment of detections to tracks, without a dense cost matrix.

A detection can match a track only strictly inside the track's gate radius r (the paper: "less
than the circle's radius"). Among those pairs the matching maximises ``sum(r - d)``: each match
is worth how far inside the gate it lies, and leaving a track unmatched costs nothing. That is
what a dense Hungarian solve gives on the matrix ``min(0, d - r)`` (zero outside the gates).

The pairs inside the gates come from a sweep over x (``gated_pairs``). Pairs whose track and
detection have no other candidate (most of them) are matched at once. The contested rest is
small at crowd densities (a few dozen tracks), and is solved by scipy on one small matrix of its
own rows and columns; when it is larger it is cut along connected components into blocks of
about ``BLOCK_ROWS`` rows, so the solve stays near linear in the crowd size. With distinct
gains the optimum is unique, so this gives exactly the dense solve's matching.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdtrack._arrays import concat_ranges

#: Contested parts with more tracks than this are split into blocks of whole components.
BLOCK_ROWS = 96


def gated_pairs(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(track, detection, distance) of every pair closer than the track's radius, sorted by track.

    A sweep over x: the detections sorted by x, each track reads the run within its radius in x
    (one binary search for both ends of all runs), and the exact distance keeps the pairs inside.
    The runs hold about ``2 r / width`` of the detections, a few per track at crowd densities.

    >>> t, d, dist = gated_pairs(np.array([[0.0, 0.0]]), np.array([10.0]), np.array([[3.0, 4.0], [20.0, 0.0]]))
    >>> t.tolist(), d.tolist(), dist.tolist()
    ([0], [0], [5.0])
    """
    empty = np.zeros(0, np.int64)
    n = len(track_xy)
    if n == 0 or len(det_xy) == 0:
        return empty, empty, np.zeros(0)
    order = np.argsort(det_xy[:, 0])
    tx = track_xy[:, 0]
    # a run ends before the first x >= tx + r: |dx| = r lies outside the strict gate anyway
    ends = np.searchsorted(det_xy[:, 0].take(order), np.concatenate([tx - radius, tx + radius]))
    lo, hi = ends[:n], ends[n:]
    t = np.repeat(np.arange(n), hi - lo)
    d = order.take(concat_ranges(lo, hi))
    delta = track_xy.take(t, axis=0) - det_xy.take(d, axis=0)
    dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    inside = dist < radius.take(t)
    return t.compress(inside), d.compress(inside), dist.compress(inside)


def best_matching(t: np.ndarray, d: np.ndarray, gain: np.ndarray, track_x: np.ndarray, det_x: np.ndarray
                  ) -> np.ndarray:
    """Indices of the chosen pairs, maximising the total gain, in increasing order.

    Args:
        t, d: (P,) track and detection of each candidate pair (any order, no duplicates).
        gain: (P,) positive worth of each pair.
        track_x, det_x: x of every track and detection, to cut large problems into strips.

    >>> x = np.zeros(2)
    >>> best_matching(np.array([0, 0, 1]), np.array([0, 1, 0]), np.array([5.0, 1.0, 5.0]), x, x).tolist()
    [1, 2]
    """
    if len(t) == 0:
        return np.zeros(0, np.int64)
    alone = (np.bincount(t).take(t) == 1) & (np.bincount(d).take(d) == 1)
    if alone.all():
        return np.arange(len(t))
    rest = np.flatnonzero(~alone)
    chosen = np.concatenate([np.flatnonzero(alone), rest.take(_solve_contested(
        t.take(rest), d.take(rest), gain.take(rest), track_x, det_x))])
    chosen.sort()
    return chosen


def gated_matching(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matched (track indices, detection indices), maximising ``sum(radius - distance)``.

    Args:
        track_xy: (T, 2) predicted track positions, px.
        radius: (T,) gate radius of each track, px.
        det_xy: (D, 2) detections, px.

    >>> t, d = gated_matching(np.array([[0.0, 0.0], [6.0, 0.0]]), np.array([10.0, 10.0]),
    ...                       np.array([[5.0, 0.0], [11.0, 0.0]]))  # 5 + 5 beats the single 9
    >>> t.tolist(), d.tolist()
    ([0, 1], [0, 1])
    """
    t, d, dist = gated_pairs(track_xy, radius, det_xy)
    chosen = best_matching(t, d, radius.take(t) - dist, track_xy[:, 0], det_xy[:, 0])
    return t.take(chosen), d.take(chosen)


def _solve_contested(t: np.ndarray, d: np.ndarray, gain: np.ndarray, track_x: np.ndarray,
                     det_x: np.ndarray) -> np.ndarray:
    """Chosen pairs among those sharing a track or a detection, by scipy on blocks of whole components.

    Up to ``BLOCK_ROWS`` contested tracks form one block. More are cut into strips along x: the
    tracks and detections ordered by x, a cut falls wherever no pair spans it (so no component is
    cut), and consecutive strips are joined into blocks of about ``BLOCK_ROWS`` tracks.
    """
    row, n_rows = _compact(t)
    col, n_cols = _compact(d)
    if n_rows <= BLOCK_ROWS:
        return _solve_block(row, col, gain, np.arange(len(t)))
    tracks, dets = _first_of_each(row, n_rows), _first_of_each(col, n_cols)
    track_x, det_x = track_x.take(t.take(tracks)), det_x.take(d.take(dets))
    n = n_rows + n_cols  # nodes: the contested tracks, then the contested detections
    order = np.concatenate([track_x, det_x]).argsort(kind="stable")
    pos = np.empty(n, np.int64)
    pos[order] = np.arange(n)
    a, b = pos.take(row), pos.take(col + n_rows)
    spanning = np.cumsum(np.bincount(np.minimum(a, b), minlength=n) - np.bincount(np.maximum(a, b), minlength=n))
    strip_at = np.concatenate([[0], np.cumsum(spanning[:-1] == 0)])  # strip of each position in x order
    tracks_in_strip = np.bincount(strip_at, weights=order < n_rows)
    block_at = ((np.cumsum(tracks_in_strip) - tracks_in_strip) // BLOCK_ROWS).astype(np.int64).take(strip_at)
    node_block = block_at.take(pos)
    row_block, col_block = node_block[:n_rows], node_block[n_rows:]
    block = row_block.take(row)
    row, col = _rank_within(row_block).take(row), _rank_within(col_block).take(col)
    by_block = np.argsort(block, kind="stable")
    parts = np.split(by_block, np.flatnonzero(np.diff(block.take(by_block))) + 1)
    return np.concatenate([_solve_block(row, col, gain, part) for part in parts])


def _compact(node: np.ndarray) -> tuple[np.ndarray, int]:
    """Nodes renumbered 0 .. n-1 in increasing order, and n.

    >>> [x.tolist() if hasattr(x, "tolist") else x for x in _compact(np.array([7, 3, 7]))]
    [[1, 0, 1], 2]
    """
    present = np.zeros(int(node.max()) + 1, dtype=bool)
    present[node] = True
    rank = present.cumsum()
    return rank.take(node) - 1, int(rank[-1])


def _first_of_each(index: np.ndarray, n: int) -> np.ndarray:
    """Position of one occurrence of each value 0 .. n-1 in ``index``."""
    first = np.empty(n, np.int64)
    first[index] = np.arange(len(index))
    return first


def _rank_within(group: np.ndarray) -> np.ndarray:
    """Rank of every element among those of its group, in index order.

    >>> _rank_within(np.array([1, 0, 1, 1])).tolist()
    [0, 0, 1, 2]
    """
    order = np.argsort(group, kind="stable")
    count = np.bincount(group)
    rank = np.empty(len(group), np.int64)
    rank[order] = np.arange(len(group)) - (np.cumsum(count) - count).take(group.take(order))
    return rank


def _solve_block(row: np.ndarray, col: np.ndarray, gain: np.ndarray, part: np.ndarray) -> np.ndarray:
    """Chosen pairs of one block (``part`` indexes its pairs), on its dense matrix ``-gain`` (0 elsewhere)."""
    r, c = row.take(part), col.take(part)
    cost = np.zeros((int(r.max()) + 1, int(c.max()) + 1))
    cost[r, c] = -gain.take(part)
    at = np.full(cost.shape, -1)
    at[r, c] = part
    pr, pc = linear_sum_assignment(cost)
    got = at[pr, pc]
    return got.compress(got >= 0)
