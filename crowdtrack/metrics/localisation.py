"""DroneCrowd localisation AP: L-mAP and L-AP@10/15/20 (``docs/evaluation.md``, "Localisation").

In each frame, detections in order of decreasing confidence each take the nearest free ground-
truth point within d px. That greedy rule is sequential inside a frame but independent across
frames, so it runs in rounds: round r handles the r-th detection of every frame of every
sequence at once, for all 25 distance thresholds together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import concat_ranges
from crowdtrack.metrics._average_precision import pooled_ap
from crowdtrack.metrics.similarity import point_distance_pairs

#: L-mAP averages AP over these distance thresholds (px).
LOCALISATION_DISTANCES = tuple(float(d) for d in range(1, 26))


@dataclass(frozen=True, slots=True)
class LocalisationResult:
    """AP (x 100) at each distance threshold, and the counts behind it."""

    distances: tuple[float, ...]
    ap: np.ndarray  # (D,)
    num_gt: int
    num_detections: int

    def at(self, distance: float) -> float:
        """AP at one distance threshold (L-AP@10 is ``at(10)``)."""
        return float(self.ap[self.distances.index(distance)])

    @property
    def l_map(self) -> float:
        """Mean AP over the thresholds."""
        return float(np.mean(self.ap))


def greedy_point_matches(
    gt_frame: np.ndarray,
    gt_xy: np.ndarray,
    det_frame: np.ndarray,
    det_xy: np.ndarray,
    det_conf: np.ndarray,
    distances: tuple[float, ...] = LOCALISATION_DISTANCES,
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy per-frame matching of detections to ground-truth points.

    Args:
        gt_frame, det_frame: frame keys (unique across sequences when several are pooled).
        gt_xy, det_xy: points in px.
        det_conf: detection confidences.
        distances: distance thresholds.

    Returns:
        ``(order, tp)``: the detections in pooling order (frame, then confidence descending,
        stable) and ``tp (D, N)`` bool in that order.
    """
    order = np.lexsort((-det_conf, det_frame))
    det_frame, det_xy = det_frame[order], det_xy[order]
    n_det, n_d = len(det_frame), len(distances)
    tp = np.zeros((n_d, n_det), dtype=bool)
    if n_det == 0 or len(gt_frame) == 0:
        return order, tp
    first_of_frame = np.concatenate([[True], det_frame[1:] != det_frame[:-1]])
    starts = np.flatnonzero(first_of_frame)
    rank = np.arange(n_det) - np.repeat(starts, np.diff(np.append(starts, n_det)))
    di, gj, dist = point_distance_pairs(det_frame, det_xy, gt_frame, gt_xy, radius=max(distances))
    by = np.lexsort((gj, dist, di))  # per detection: nearest first, then ground-truth order
    di, gj, dist = di[by], gj[by], dist[by]
    seg_start = np.searchsorted(di, np.arange(n_det))
    seg_stop = np.searchsorted(di, np.arange(n_det), side="right")
    thr = np.asarray(distances)[:, None]
    taken = np.zeros((n_d, len(gt_frame)), dtype=bool)
    has_pair = seg_stop > seg_start
    for r in range(int(rank.max()) + 1):
        active = np.flatnonzero((rank == r) & has_pair)
        if len(active) == 0:
            continue
        cand = concat_ranges(seg_start[active], seg_stop[active])
        free = ~taken[:, gj[cand]] & (dist[cand][None, :] <= thr)
        lens = seg_stop[active] - seg_start[active]
        local = np.concatenate([[0], np.cumsum(lens)[:-1]])
        pos = np.where(free, np.arange(len(cand))[None, :], len(cand))
        first = np.minimum.reduceat(pos, local, axis=1)  # (D, active)
        hit = first < (local + lens)[None, :]
        d_idx, a_idx = np.nonzero(hit)
        taken[d_idx, gj[cand[first[d_idx, a_idx]]]] = True
        tp[d_idx, active[a_idx]] = True
    return order, tp


def localisation_ap(
    gt_frame: np.ndarray,
    gt_xy: np.ndarray,
    det_frame: np.ndarray,
    det_xy: np.ndarray,
    det_conf: np.ndarray,
    distances: tuple[float, ...] = LOCALISATION_DISTANCES,
) -> LocalisationResult:
    """L-AP at each distance, pooled over every frame given.

    >>> r = localisation_ap(np.array([1]), np.array([[0., 0.]]), np.array([1, 1]),
    ...                     np.array([[3., 4.], [50., 50.]]), np.array([0.9, 0.8]), distances=(4.0, 5.0))
    >>> r.ap.tolist()
    [0.0, 100.0]
    """
    order, tp = greedy_point_matches(gt_frame, gt_xy, det_frame, det_xy, det_conf, distances)
    ap = pooled_ap(det_conf[order], tp, len(gt_frame), safe_precision=True)
    return LocalisationResult(tuple(distances), ap, len(gt_frame), len(det_frame))
