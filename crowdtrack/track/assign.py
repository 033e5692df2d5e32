"""Gated minimum-distance assignment of detections to tracks, without a dense cost matrix.

A detection can match a track only strictly inside the track's gate radius r (the paper: "less
than the circle's radius"). Among those pairs the matching maximises ``sum(r - d)``: each match
is worth how far inside the gate it lies, and leaving a track unmatched costs nothing. That is
what a dense Hungarian solve gives on the matrix ``min(0, d - r)`` (zero outside the gates).
``best_matching`` takes any positive worth per pair: the ``crowdtrack`` tracker preset's is
``1 - (d / r)^2`` (``TrackerConfig.GateConfig.relative_gain``).

The pairs inside the gates come from a sweep over x (``gated_pairs``; when there are at most
``DENSE_PAIRS`` track-detection pairs in all, every distance is measured instead). Pairs whose
track and detection have no other candidate (most of them) are matched at once; in larger
contested sets, pairs that a private pair of their track or detection beats are dropped first
(they are in no best matching). The contested rest, a few dozen tracks at DroneCrowd densities,
is solved by scipy on one matrix of just its own rows and columns (one call costs less than
splitting it into its connected components in numpy or Python); beyond ``BLOCK_ROWS`` tracks it
is cut, between components, into strips along x, so the solve stays near linear in the crowd
size. With distinct gains the optimum is unique, so this gives exactly the dense solve's
matching.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Gate search columns per (largest) gate radius: finer columns read fewer needless candidates.
COLUMNS_PER_RADIUS = 4

#: Up to this many track-detection pairs in all, the gate search measures every distance (a few
#: calls) instead of sweeping columns: the sweep pays off for whole frames, not for relinking's
#: candidates against a handful of new tracks.
DENSE_PAIRS = 2048

#: With more contested pairs than this, pairs beaten by a private pair of their track or detection
#: are dropped before the solve (below it the few extra calls cost more than they save).
PRUNE_CONTESTED = 48

#: Contested parts with more tracks than this are split into blocks of whole components (256 was
#: the fastest of 96 / 160 / 256 on the densest simulated DroneCrowd sequences).
BLOCK_ROWS = 256


def gated_pairs(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(track, detection, distance) of every pair closer than the track's radius, sorted by track.

    A sweep over x without binary searches: the detections are binned into columns a quarter of
    the largest radius wide (a radix sort of small integers), each track reads the run of columns
    its gate overlaps from a table of column offsets, and the exact distance keeps the pairs
    inside. The runs hold a few detections per track at crowd densities; binary searches, whose
    branches the processor cannot predict, cost more than the whole rest.

    >>> t, d, dist = gated_pairs(np.array([[0.0, 0.0]]), np.array([10.0]), np.array([[3.0, 4.0], [20.0, 0.0]]))
    >>> t.tolist(), d.tolist(), dist.tolist()
    ([0], [0], [5.0])
    """
    n = len(track_xy)
    if n == 0 or len(det_xy) == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty, np.zeros(0)
    if n * len(det_xy) <= DENSE_PAIRS:  # few pairs in all (relinking's handful of new tracks): fewer calls
        diff = track_xy[:, None, :] - det_xy[None, :, :]
        dist = np.sqrt((diff * diff).sum(axis=2))
        t, d = (dist < radius[:, None]).nonzero()
        return t, d, dist[t, d]
    x0 = float(det_xy[:, 0].min())
    per_px = COLUMNS_PER_RADIUS / float(radius.max())
    span = (float(det_xy[:, 0].max()) - x0) * per_px
    if span >= 32000:  # an absurd spread of points: fewer, wider columns so they fit in int16
        per_px *= 32000 / span
    column = ((det_xy[:, 0] - x0) * per_px).astype(np.int16)
    order = column.argsort(kind="stable")
    n_columns = int(column.take(order[-1])) + 1
    column_start = np.zeros(n_columns + 1, np.int64)
    column_start[1:] = np.bincount(column, minlength=n_columns).cumsum()
    tx, reach = (track_xy[:, 0] - x0) * per_px, radius * per_px
    edges = np.concatenate([tx - reach, tx + reach])
    edges = np.floor(edges, out=edges)
    edges[n:] += 1.0  # runs end after the last column the gate overlaps
    edges = edges.clip(0, n_columns).astype(np.int64)
    lo, hi = column_start.take(edges[:n]), column_start.take(edges[n:])
    count = hi - lo
    t = np.arange(n).repeat(count)
    d = order.take(np.arange(len(t)) + (lo - (count.cumsum() - count)).take(t))
    a, b = track_xy.take(t, axis=0), det_xy.take(d, axis=0)
    dx, dy = a[:, 0] - b[:, 0], a[:, 1] - b[:, 1]
    dist = np.sqrt(dx * dx + dy * dy)
    keep = (dist < radius.take(t)).nonzero()[0]
    return t.take(keep), d.take(keep), dist.take(keep)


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
    deg_t, deg_d = np.bincount(t), np.bincount(d)
    private_t, private_d = deg_t.take(t) == 1, deg_d.take(d) == 1  # the pair is its track's / detection's only one
    alone = private_t & private_d
    if len(t) - np.count_nonzero(alone) <= PRUNE_CONTESTED:
        return _alone_then_contested(t, d, gain, alone, track_x, det_x)
    # A pair worth less than a pair its track has to itself (a detection no other track can take) is
    # in no best matching: swapping to the private detection gains and frees the other one. The same
    # for detections. This halves the contested tracks of DroneCrowd frames.
    best_t, best_d = np.zeros(len(deg_t)), np.zeros(len(deg_d))
    np.maximum.at(best_t, t.compress(private_d), gain.compress(private_d))
    np.maximum.at(best_d, d.compress(private_t), gain.compress(private_t))
    kept = np.flatnonzero((gain >= best_t.take(t)) & (gain >= best_d.take(d)))
    t, d, gain = t.take(kept), d.take(kept), gain.take(kept)
    alone = (np.bincount(t).take(t) == 1) & (np.bincount(d).take(d) == 1)
    return kept.take(_alone_then_contested(t, d, gain, alone, track_x, det_x))


def _alone_then_contested(t: np.ndarray, d: np.ndarray, gain: np.ndarray, alone: np.ndarray, track_x: np.ndarray,
                          det_x: np.ndarray) -> np.ndarray:
    """``best_matching`` once it is known which pairs are ``alone`` (no rival on either side)."""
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

    ``_arrays.unique_inverse`` does the same with its checks (negative keys, table size) and the
    unique values besides; in this per-frame path those extra calls cost 2-4 % of the tracker's
    frame rate on the replay (measured), so the bare table stays here.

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
