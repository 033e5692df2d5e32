"""Gated minimum-distance assignment of detections to tracks, without a dense cost matrix.

A detection can match a track only strictly inside the track's gate radius r (the paper: "less
than the circle's radius"). Among those pairs the matching maximises ``sum(r - d)``: each match
is worth how far inside the gate it lies, and leaving a track unmatched costs nothing. That is
what a dense Hungarian solve gives on the matrix ``min(0, d - r)`` (zero outside the gates).

The pairs inside the gates come from a sweep over x (``gated_pairs``). Pairs whose track and
detection have no other candidate (most of them) are matched at once; the contested rest falls
apart into connected components: a star takes its best pair, a component of a few cells is
searched exhaustively, a larger one is solved by scipy on its own small matrix. With distinct
distances the optimum is unique, so the components give exactly the dense solve's matching.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdtrack._arrays import concat_ranges


def gated_pairs(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(track, detection, distance) of every pair closer than the track's radius, sorted by track.

    A sweep over x: the detections sorted by x, each track reads the run within its radius in x
    (two binary searches for all tracks at once), and the exact distance keeps the pairs inside.
    The runs hold about ``2 r / width`` of the detections, a few per track at crowd densities.

    >>> t, d, dist = gated_pairs(np.array([[0.0, 0.0]]), np.array([10.0]), np.array([[3.0, 4.0], [20.0, 0.0]]))
    >>> t.tolist(), d.tolist(), dist.tolist()
    ([0], [0], [5.0])
    """
    empty = np.zeros(0, np.int64)
    if len(track_xy) == 0 or len(det_xy) == 0:
        return empty, empty, np.zeros(0)
    order = np.argsort(det_xy[:, 0])
    xs = det_xy[:, 0].take(order)
    tx = track_xy[:, 0]
    lo = np.searchsorted(xs, tx - radius, side="left")
    hi = np.searchsorted(xs, tx + radius, side="right")
    t = np.repeat(np.arange(len(track_xy)), hi - lo)
    d = order.take(concat_ranges(lo, hi))
    delta = track_xy.take(t, axis=0) - det_xy.take(d, axis=0)
    dist = np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1])
    inside = dist < radius.take(t)
    return t.compress(inside), d.compress(inside), dist.compress(inside)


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
    if len(t) == 0:
        return t, d
    gain = radius.take(t) - dist
    alone = (np.bincount(t).take(t) == 1) & (np.bincount(d).take(d) == 1)
    if alone.all():
        return t, d
    rest = np.flatnonzero(~alone)
    picked = _solve_contested(t.take(rest).tolist(), d.take(rest).tolist(), gain.take(rest))
    mt = np.concatenate([t.compress(alone), t.take(rest.take(picked))])
    md = np.concatenate([d.compress(alone), d.take(rest.take(picked))])
    order = np.argsort(mt)
    return mt.take(order), md.take(order)


def _solve_contested(t: list[int], d: list[int], gain: np.ndarray) -> np.ndarray:
    """Indices of the chosen pairs among those sharing a track or a detection, per connected component.

    The contested pairs are few (a fraction of the frame's people) and their components small, so
    this runs in plain Python, which costs less than numpy's calls at that size: a union-find
    for the components, the best pair of a star (one track or one detection), and scipy on its
    own small matrix for anything larger.
    """
    offset = max(t) + 1  # node of detection j: offset + j
    parent = list(range(offset + max(d) + 1))

    def find(node: int) -> int:
        while parent[node] != node:
            parent[node] = parent[parent[node]]  # path halving
            node = parent[node]
        return node

    for ti, di in zip(t, d, strict=True):
        a, b = find(ti), find(offset + di)
        if a != b:
            parent[a] = b
    groups: dict[int, list[int]] = {}
    for i, ti in enumerate(t):
        groups.setdefault(find(ti), []).append(i)
    gains = gain.tolist()
    chosen: list[int] = []
    for members in groups.values():
        rows = {t[i] for i in members}
        cols = {d[i] for i in members}
        if len(rows) == 1 or len(cols) == 1:
            chosen.append(max(members, key=gains.__getitem__))
        elif len(rows) == 2 and len(cols) == 2:
            chosen.extend(_two_by_two(members, t, d, gains))
        elif len(rows) * len(cols) <= SEARCH_CELLS:
            chosen.extend(_search(members, t, d, gains))
        else:
            chosen.extend(_solve_matrix(members, t, d, gain, sorted(rows), sorted(cols)))
    return np.array(chosen, dtype=np.int64)


#: Components with at most this many cells are solved by exhaustive search in Python.
SEARCH_CELLS = 9


def _two_by_two(members: list[int], t: list[int], d: list[int], gains: list[float]) -> list[int]:
    """Two tracks, two detections (the commonest contested case): the best single pair or crossing pair."""
    best_total, best = -1.0, []
    for a in members:
        if gains[a] > best_total:
            best_total, best = gains[a], [a]
        for b in members:
            if t[b] != t[a] and d[b] != d[a] and a < b and gains[a] + gains[b] > best_total:
                best_total, best = gains[a] + gains[b], [a, b]
    return best


def _search(members: list[int], t: list[int], d: list[int], gains: list[float]) -> list[int]:
    """Best set of pairs with no shared track or detection, by depth-first search over the tracks."""
    by_track: dict[int, list[int]] = {}
    for i in members:
        by_track.setdefault(t[i], []).append(i)
    options = list(by_track.values())
    best: tuple[float, list[int]] = (-1.0, [])

    def visit(k: int, used: frozenset[int], total: float, picked: list[int]) -> None:
        nonlocal best
        if k == len(options):
            if total > best[0]:
                best = (total, picked)
            return
        visit(k + 1, used, total, picked)  # this track stays unmatched
        for i in options[k]:
            if d[i] not in used:
                visit(k + 1, used | {d[i]}, total + gains[i], [*picked, i])

    visit(0, frozenset(), 0.0, [])
    return best[1]


def _solve_matrix(members: list[int], t: list[int], d: list[int], gain: np.ndarray, rows: list[int],
                  cols: list[int]) -> list[int]:
    """One component on its small matrix (scipy), as pair indices."""
    row_of, col_of = {v: i for i, v in enumerate(rows)}, {v: i for i, v in enumerate(cols)}
    idx = np.array(members)
    r, c = [row_of[t[i]] for i in members], [col_of[d[i]] for i in members]
    cost = np.zeros((len(rows), len(cols)))
    cost[r, c] = -gain.take(idx)
    at = np.full(cost.shape, -1)
    at[r, c] = idx
    pr, pc = linear_sum_assignment(cost)
    got = at[pr, pc]
    return got[got >= 0].tolist()
