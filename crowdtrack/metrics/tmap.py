"""DroneCrowd trajectory AP: T-mAP and T-AP@10/15/20, as the toolkit's ``evaluateTrackA`` computes them.

A predicted track matches a ground-truth track when the fraction of their joint frames in which
they lie within 25 px (the *matched ratio*) reaches a threshold o. Predictions, ranked by their
mean confidence, take greedily the free ground-truth track of highest ratio; the resulting
true and false positives of all sequences are pooled into one precision/recall curve per o.
T-AP@10 is the AP at o = 0.10 and T-mAP the mean over o in {0.10, 0.15, 0.20}
(``docs/evaluation.md``, "Why T-mAP is not a distance sweep", shows why the paper's columns are these).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import presence_bits, unique_inverse
from crowdtrack.metrics._average_precision import pooled_ap
from crowdtrack.metrics.similarity import Candidates, same_frame_pairs
from crowdtrack.types import MotTable

#: The toolkit's ``defaultIOUthr``: one distance threshold, in px.
TRACK_DISTANCE = 25.0
#: The toolkit's ``defaultTrackThr``: matched-ratio thresholds.
RATIO_THRESHOLDS = (0.10, 0.15, 0.20)
#: The full grid behind ``--tap-grid``.
DISTANCE_GRID = tuple(float(d) for d in range(1, 26))


@dataclass(frozen=True, slots=True, eq=False)
class TrackAPSequence:
    """One sequence's contribution to the pooled trajectory AP.

    Attributes:
        confidence: (M,) mean confidence per predicted track, in the toolkit's per-video order.
        tp: (D, O, M) bool, true positive at distance D and ratio O.
        num_gt_tracks: ground-truth tracks of the sequence.
    """

    confidence: np.ndarray
    tp: np.ndarray
    num_gt_tracks: int


@dataclass(frozen=True, slots=True)
class TrackAPResult:
    """Pooled AP (x 100) at each (distance, ratio) of the grid evaluated."""

    distances: tuple[float, ...]
    ratios: tuple[float, ...]
    ap: np.ndarray  # (D, O)

    def at(self, distance: float, ratio: float) -> float:
        """AP at one grid point."""
        return float(self.ap[self.distances.index(distance), self.ratios.index(ratio)])

    @property
    def t_map(self) -> float:
        """Mean AP over the ratios at 25 px: the paper's T-mAP."""
        return float(np.mean(self.ap[self.distances.index(TRACK_DISTANCE)]))


def _toolkit_centres(box: np.ndarray) -> np.ndarray:
    """Box centres as ``(bb1 + bb3) / 2`` with ``bb3 = x + w - 1`` (the toolkit's inclusive boxes)."""
    x0, y0 = box[:, 0], box[:, 1]
    return np.column_stack([(x0 + ((x0 + box[:, 2]) - 1)) / 2, (y0 + ((y0 + box[:, 3]) - 1)) / 2])


def track_ap_sequence(
    gt: MotTable,
    pred: MotTable,
    num_frames: int,
    distances: tuple[float, ...] = (TRACK_DISTANCE,),
    ratios: tuple[float, ...] = RATIO_THRESHOLDS,
    gt_frame_limit: int | None = None,
    candidates: Candidates | None = None,
) -> TrackAPSequence:
    """True/false positives of one sequence's predicted tracks (``evaluateTrackA``, one video).

    Args:
        gt: ground-truth rows (frame-sorted, file order within a frame).
        pred: predicted rows (frame-sorted); every prediction counts as a person (label 1).
        num_frames: sequence length.
        distances: distance thresholds in px (the paper: 25 only).
        ratios: matched-ratio thresholds.
        gt_frame_limit: ignore ground truth after this frame; the toolkit hard-codes 300.
        candidates: same-frame (gt row, pred row) pairs holding every pair whose toolkit box
            centres lie within ``max(distances)``; searched here when not given.
    """
    if gt_frame_limit is not None:
        keep = gt.frame <= gt_frame_limit
        gt = gt.take(keep)
        if candidates is not None:
            new_row = np.cumsum(keep) - 1
            ok = keep[candidates[0]]
            candidates = (new_row[candidates[0][ok]], candidates[1][ok])
    # Ground-truth tracks in order of first appearance (frames ascending, file order inside).
    gt_ids, gt_inv = unique_inverse(gt.id, int(gt.id.max()) + 1 if len(gt) else 0)
    first = np.full(len(gt_ids), len(gt))
    np.minimum.at(first, gt_inv, np.arange(len(gt)))
    rank = np.empty(len(gt_ids), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(gt_ids))
    gt_track = rank[gt_inv]
    n_gt = len(gt_ids)
    # Predicted tracks by increasing id, then stably by mean confidence, descending.
    pred_ids, pred_inv = unique_inverse(pred.id, int(pred.id.max()) + 1 if len(pred) else 0)
    n_pred = len(pred_ids)
    pred_len = np.bincount(pred_inv, minlength=n_pred)
    mean_conf = np.bincount(pred_inv, weights=pred.conf, minlength=n_pred) / np.maximum(1, pred_len)
    order = np.argsort(-mean_conf, kind="stable")
    pred_rank = np.empty(n_pred, dtype=np.int64)
    pred_rank[order] = np.arange(n_pred)
    pred_track = pred_rank[pred_inv]
    pred_len = pred_len[order]
    gt_len = np.bincount(gt_track, minlength=n_gt)

    tp = np.zeros((len(distances), len(ratios), n_pred), dtype=bool)
    gt_centre, pred_centre = _toolkit_centres(gt.box), _toolkit_centres(pred.box)
    if candidates is None:
        candidates = same_frame_pairs(gt.frame, gt_centre, pred.frame, pred_centre, radius=max(distances))
    gi, pj = candidates
    d = pred_centre.take(pj, axis=0) - gt_centre.take(gi, axis=0)
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    near = dist <= max(distances)
    gi, pj, dist = gi.compress(near), pj.compress(near), dist.compress(near)
    if len(gi):
        key = pred_track[pj] * n_gt + gt_track[gi]
        keys, inv = unique_inverse(key, n_pred * n_gt)
        m, n = keys // n_gt, keys % n_gt
        bits_m = presence_bits(pred_track, pred.frame, n_pred, num_frames)
        bits_n = presence_bits(gt_track, gt.frame, n_gt, num_frames)
        common = np.bitwise_count(bits_m[m] & bits_n[n]).sum(axis=1).astype(np.int64)
        total = pred_len[m] + gt_len[n] - common
        for a, thr in enumerate(distances):
            matched = np.bincount(inv, weights=(dist <= thr), minlength=len(keys))
            ratio = matched / total
            for b, o in enumerate(ratios):
                tp[a, b] = _greedy(m, n, ratio, o, n_pred, n_gt)
    return TrackAPSequence(confidence=mean_conf[order], tp=tp, num_gt_tracks=n_gt)


def _greedy(m: np.ndarray, n: np.ndarray, ratio: np.ndarray, threshold: float, n_pred: int, n_gt: int) -> np.ndarray:
    """Predictions in rank order take the free ground-truth track of highest ratio (first on ties)."""
    ok = ratio >= threshold
    m, n, ratio = m[ok], n[ok], ratio[ok]
    order = np.lexsort((n, -ratio, m))
    hit = np.zeros(n_pred, dtype=bool)
    taken = np.zeros(n_gt, dtype=bool)
    for mi, ni in zip(m[order].tolist(), n[order].tolist(), strict=True):
        if not hit[mi] and not taken[ni]:
            hit[mi] = True
            taken[ni] = True
    return hit


def pooled_track_ap(
    sequences: list[TrackAPSequence],
    distances: tuple[float, ...] = (TRACK_DISTANCE,),
    ratios: tuple[float, ...] = RATIO_THRESHOLDS,
) -> TrackAPResult:
    """AP over all sequences pooled in list order (``calcAP``).

    >>> s = TrackAPSequence(np.array([0.9, 0.5]), np.array([[[True, False]]]), num_gt_tracks=2)
    >>> pooled_track_ap([s], distances=(25.0,), ratios=(0.1,)).ap.tolist()
    [[50.0]]
    """
    confidence = np.concatenate([s.confidence for s in sequences])
    tp = np.concatenate([s.tp for s in sequences], axis=2)
    n = sum(s.num_gt_tracks for s in sequences)
    flat = tp.reshape(len(distances) * len(ratios), -1)
    ap = pooled_ap(confidence, flat, n).reshape(len(distances), len(ratios))
    return TrackAPResult(distances=tuple(distances), ratios=tuple(ratios), ap=ap)
