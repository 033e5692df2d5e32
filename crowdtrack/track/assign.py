"""Gated minimum-distance assignment of detections to tracks, without a dense cost matrix.

A detection can match a track only strictly inside the track's gate radius r (the paper: "less
than the circle's radius"). Among those pairs the matching maximises ``sum(r - d)``: each match
is worth how far inside the gate it lies, and leaving a track unmatched costs nothing. That is
what a dense Hungarian solve gives on the matrix ``min(0, d - r)`` (zero outside the gates).

The pairs inside the gates come from a KD-tree query; pairs whose track and detection have no
other candidate (almost all of them at a 10 px gate) are matched at once, and the contested rest
splits into connected components, each solved by scipy on its own small matrix. With distinct
distances the optimum is unique, so the components give exactly the dense solve's matching.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def gated_pairs(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(track, detection, distance) of every pair closer than the track's radius.

    >>> t, d, dist = gated_pairs(np.array([[0.0, 0.0]]), np.array([10.0]), np.array([[3.0, 4.0], [20.0, 0.0]]))
    >>> t.tolist(), d.tolist(), dist.tolist()
    ([0], [0], [5.0])
    """
    empty = np.zeros(0, np.int64)
    if len(track_xy) == 0 or len(det_xy) == 0:
        return empty, empty, np.zeros(0)
    found = cKDTree(track_xy).sparse_distance_matrix(cKDTree(det_xy), float(radius.max()), output_type="ndarray")
    t, d, dist = found["i"].astype(np.int64), found["j"].astype(np.int64), found["v"]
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
    matched_t, matched_d = [t.compress(alone)], [d.compress(alone)]
    rest = np.flatnonzero(~alone)
    if len(rest):
        rt, rd = _solve_contested(t.take(rest), d.take(rest), gain.take(rest))
        matched_t.append(rt)
        matched_d.append(rd)
    mt, md = np.concatenate(matched_t), np.concatenate(matched_d)
    order = np.argsort(mt)
    return mt.take(order), md.take(order)


def _solve_contested(t: np.ndarray, d: np.ndarray, gain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximum-gain matching of the pairs that share a track or a detection, per connected component."""
    tracks, ti = np.unique(t, return_inverse=True)
    dets, di = np.unique(d, return_inverse=True)
    n_t = len(tracks)
    graph = coo_matrix((np.ones(len(t)), (ti, di + n_t)), shape=(n_t + len(dets),) * 2)
    _, label = connected_components(graph, directed=False)
    comp = label.take(ti)
    order = np.argsort(comp, kind="stable")
    bounds = np.flatnonzero(np.diff(comp.take(order))) + 1
    out_t, out_d = [], []
    for part in np.split(order, bounds):
        rows, r = np.unique(ti.take(part), return_inverse=True)
        cols, c = np.unique(di.take(part), return_inverse=True)
        cost = np.zeros((len(rows), len(cols)))
        cost[r, c] = -gain.take(part)
        pr, pc = linear_sum_assignment(cost)
        keep = cost[pr, pc] < 0
        out_t.append(tracks.take(rows.take(pr.compress(keep))))
        out_d.append(dets.take(cols.take(pc.compress(keep))))
    return np.concatenate(out_t), np.concatenate(out_d)
