"""Sparse similarity between ground-truth and predicted rows of one sequence.

TrackEval builds a dense |gt| x |pred| similarity matrix per frame; almost all of it is zero
(two 20 x 20 boxes overlap only within 20 px). Here only the pairs that can be non-zero are found,
for all frames at once, by a grid join on (frame, cell) keys. The similarity of each pair is computed with
exactly TrackEval's arithmetic, so that the assignments built on it reproduce TrackEval's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import concat_ranges, dense_keys, select

EPS = float(np.finfo(float).eps)


@dataclass(frozen=True, slots=True, eq=False)
class PairSet:
    """Pairs (ground-truth row, predicted row) of the same frame with similarity > 0.

    Attributes:
        gt_row: (P,) int64 index into the ground-truth rows.
        pred_row: (P,) int64 index into the predicted rows.
        sim: (P,) float64 similarity in (0, 1].

    Pairs are sorted by ground-truth row, then predicted row; with rows sorted by frame this is
    frame order, then the row order of TrackEval's per-frame matrices.
    """

    gt_row: np.ndarray
    pred_row: np.ndarray
    sim: np.ndarray

    def __len__(self) -> int:
        return len(self.gt_row)

    def take(self, index: np.ndarray) -> PairSet:
        """The pairs selected by an index or mask."""
        return PairSet(select(self.gt_row, index), select(self.pred_row, index), select(self.sim, index))


def same_frame_pairs(
    frame_a: np.ndarray, xy_a: np.ndarray, frame_b: np.ndarray, xy_b: np.ndarray, radius: float, p: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i, j) with ``frame_a[i] == frame_b[j]`` and ``||xy_a[i] - xy_b[j]||_p <= radius``.

    A grid join: points are binned into (frame, cell) keys with cells of side ``radius``, and
    each point of ``b`` looks up the 3 x 3 cells around its own in the sorted keys of ``a``
    (three key ranges, one per grid row).

    Args:
        frame_a, frame_b: (N,), (M,) integer frame keys.
        xy_a, xy_b: (N, 2), (M, 2) positions in px.
        radius: search radius in px (inclusive), > 0.
        p: Minkowski norm (2: Euclidean, ``np.inf``: Chebyshev, i.e. a square window).

    Returns:
        ``(i, j)`` int64 arrays sorted by i, then j.

    >>> i, j = same_frame_pairs(np.array([1, 1]), np.array([[0., 0.], [50., 0.]]),
    ...                         np.array([1, 2]), np.array([[3., 4.], [0., 0.]]), radius=5.0)
    >>> i.tolist(), j.tolist()
    ([0], [0])
    """
    empty = np.zeros(0, np.int64)
    if len(frame_a) == 0 or len(frame_b) == 0:
        return empty, empty
    xa, ya, xb, yb = xy_a[:, 0].copy(), xy_a[:, 1].copy(), xy_b[:, 0].copy(), xy_b[:, 1].copy()  # 1-D gathers
    x0, y0 = min(xa.min(), xb.min()), min(ya.min(), yb.min())
    cx_a, cy_a = np.floor((xa - x0) / radius).astype(np.int64), np.floor((ya - y0) / radius).astype(np.int64)
    cx_b, cy_b = np.floor((xb - x0) / radius).astype(np.int64), np.floor((yb - y0) / radius).astype(np.int64)
    nx = int(max(cx_a.max(), cx_b.max())) + 3  # room for the -1 / +1 neighbours
    ny = int(max(cy_a.max(), cy_b.max())) + 3
    f0 = min(int(frame_a.min()), int(frame_b.min()))
    key_a = ((frame_a - f0) * ny + cy_a + 1) * nx + cx_a + 1
    key_b = ((frame_b - f0) * ny + cy_b + 1) * nx + cx_b + 1
    order_a = np.argsort(key_a, kind="stable")
    n_keys = int(max(key_a.max(), key_b.max())) + nx + 2  # the largest key searched, plus one
    if dense_keys(n_keys, len(key_a) + len(key_b)):  # offsets of every cell in a table
        first = np.concatenate([[0], np.cumsum(np.bincount(key_a, minlength=n_keys))])

        def cell_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return first[lo], first[hi + 1]
    else:
        sorted_a = key_a[order_a]

        def cell_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.searchsorted(sorted_a, lo, side="left"), np.searchsorted(sorted_a, hi, side="right")
    found_i, found_j = [], []
    rows_b = np.arange(len(key_b))
    for dy in (-1, 0, 1):  # the cells x - 1, x, x + 1 of a grid row have consecutive keys: one range
        q = key_b + dy * nx
        start, stop = cell_range(q - 1, q + 1)
        hit = np.flatnonzero(stop > start)
        found_i.append(order_a[concat_ranges(start[hit], stop[hit])])
        found_j.append(np.repeat(rows_b[hit], (stop - start)[hit]))
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    dx, dy_ = np.abs(xa.take(i) - xb.take(j)), np.abs(ya.take(i) - yb.take(j))
    near = np.maximum(dx, dy_) if p == np.inf else np.sqrt(dx * dx + dy_ * dy_)
    keep = near <= radius
    i, j = i.compress(keep), j.compress(keep)
    order = np.argsort(i * len(frame_b) + j)
    return i.take(order), j.take(order)


def box_iou(box_a: np.ndarray, box_b: np.ndarray) -> np.ndarray:
    """Element-wise IoU of boxes ``(x, y, w, h)``, with TrackEval's exact arithmetic.

    # ref: trackeval/datasets/_base_dataset.py:251-289 (_calculate_box_ious, 'xywh')

    >>> box_iou(np.array([[0., 0., 20., 20.]]), np.array([[10., 0., 20., 20.]])).tolist()
    [0.3333333333333333]
    """
    ax0, ay0 = box_a[:, 0], box_a[:, 1]
    ax1, ay1 = ax0 + box_a[:, 2], ay0 + box_a[:, 3]
    bx0, by0 = box_b[:, 0], box_b[:, 1]
    bx1, by1 = bx0 + box_b[:, 2], by0 + box_b[:, 3]
    inter = np.maximum(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0) * np.maximum(
        np.minimum(ay1, by1) - np.maximum(ay0, by0), 0
    )
    area_a = (ax1 - ax0) * (ay1 - ay0)
    area_b = (bx1 - bx0) * (by1 - by0)
    union = area_a + area_b - inter
    inter = np.where((area_a <= EPS) | (area_b <= EPS) | (union <= EPS), 0.0, inter)
    union = np.where(union <= EPS, 1.0, union)
    return inter / union


Candidates = tuple[np.ndarray, np.ndarray]
"""Row pairs (i, j) of the same frame, a superset of the pairs a function needs (sorted by i, j)."""


def box_iou_pairs(frame_a: np.ndarray, box_a: np.ndarray, frame_b: np.ndarray, box_b: np.ndarray,
                  candidates: Candidates | None = None) -> PairSet:
    """All same-frame pairs of boxes with IoU > 0, and their IoU.

    Without ``candidates`` they are searched in a Chebyshev window as large as the largest box
    side, which holds every overlapping pair; the exact IoU then drops the rest. Candidates given
    by the caller must hold every pair within that window.
    """
    if len(frame_a) == 0 or len(frame_b) == 0:
        return PairSet(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if candidates is None:
        candidates = same_frame_pairs(frame_a, box_centres(box_a), frame_b, box_centres(box_b),
                                      radius=max_box_side(box_a, box_b), p=np.inf)
    i, j = candidates
    iou = box_iou(box_a.take(i, axis=0), box_b.take(j, axis=0))  # take: much faster than fancy indexing
    return PairSet(i, j, iou).take(iou > 0)


def box_centres(box: np.ndarray) -> np.ndarray:
    """(N, 2) centres ``(x + w / 2, y + h / 2)`` of boxes ``(x, y, w, h)``."""
    return box[:, :2] + box[:, 2:] / 2.0


def max_box_side(*boxes: np.ndarray) -> float:
    """The largest width or height among the boxes (0 for none)."""
    return float(max([b[:, 2:].max() for b in boxes if len(b)] + [0.0]))


def point_distance_pairs(
    frame_a: np.ndarray, xy_a: np.ndarray, frame_b: np.ndarray, xy_b: np.ndarray, radius: float,
    candidates: Candidates | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Same-frame point pairs within ``radius`` px, with their Euclidean distance.

    The distance is ``sqrt(dx*dx + dy*dy)`` as ``np.linalg.norm`` computes it for TrackEval's
    euclidean similarity. Candidates given by the caller must hold every pair within ``radius``.
    """
    if candidates is None:
        candidates = same_frame_pairs(frame_a, xy_a, frame_b, xy_b, radius=radius, p=2.0)
    i, j = candidates
    d = xy_a.take(i, axis=0) - xy_b.take(j, axis=0)
    dist = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    keep = dist <= radius
    return i.compress(keep), j.compress(keep), dist.compress(keep)


def point_similarity_pairs(
    frame_a: np.ndarray, xy_a: np.ndarray, frame_b: np.ndarray, xy_b: np.ndarray, tau: float = 20.0,
    candidates: Candidates | None = None,
) -> PairSet:
    """Pairs with TrackEval's euclidean similarity ``max(0, 1 - d / tau)`` > 0.

    # ref: trackeval/datasets/_base_dataset.py:291-300 (_calculate_euclidean_similarity)
    """
    i, j, dist = point_distance_pairs(frame_a, xy_a, frame_b, xy_b, radius=tau, candidates=candidates)
    sim = np.maximum(0, 1 - dist / tau)
    return PairSet(i, j, sim).take(sim > 0)
