"""Pooled precision/recall and VOC average precision, shared by T-AP and L-AP."""

from __future__ import annotations

import numpy as np


def voc_ap(recall: np.ndarray, precision: np.ndarray) -> float:
    """Area under the interpolated precision/recall curve (PASCAL VOC, all points), in [0, 1].

    # ref: DroneCrowd toolkit VOCap.m (docs/evaluation.md, "Average precision")

    >>> voc_ap(np.array([0.5, 1.0]), np.array([1.0, 0.5]))
    0.75
    """
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    step = np.flatnonzero(mrec[1:] != mrec[:-1]) + 1
    return float(np.sum((mrec[step] - mrec[step - 1]) * mpre[step]))


def pooled_ap(
    confidence: np.ndarray, tp: np.ndarray, num_positives: int, *, safe_precision: bool = False
) -> np.ndarray:
    """AP of each row of ``tp`` over items pooled in the given order.

    Args:
        confidence: (M,) item confidences, in pooling order (ties keep this order).
        tp: (R, M) bool, true-positive flags of each item for R settings; the rest are false positives.
        num_positives: number of ground-truth objects (recall's denominator).
        safe_precision: divide precision by ``max(1, TP + FP)`` (the localisation protocol).

    Returns:
        (R,) AP x 100.
    """
    if num_positives <= 0:
        raise ValueError("average precision needs at least one ground-truth object")
    order = np.argsort(-confidence, kind="stable")
    hits = tp[:, order].astype(np.int64)
    cum_tp = np.cumsum(hits, axis=1)
    cum_fp = np.cumsum(1 - hits, axis=1)
    recall = cum_tp / num_positives
    denom = cum_tp + cum_fp
    precision = cum_tp / (np.maximum(1, denom) if safe_precision else denom)
    return np.array([voc_ap(recall[r], precision[r]) * 100.0 for r in range(len(tp))])
