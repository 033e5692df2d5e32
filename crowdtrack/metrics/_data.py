"""The evaluation input of one sequence, prepared once and shared by every metric.

This is TrackEval's ``MotChallenge2DBox`` preprocessing with ``DO_PREPROC False``, which the
paper used: ground-truth rows whose ``int(conf)`` is 0 are dropped, no prediction is removed, and
the ids of each side are relabelled ``0 .. n-1`` in increasing order of the original id.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import unique_inverse
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True, eq=False)
class SequenceData:
    """Ground truth and predictions of one sequence, rows sorted by frame.

    Attributes:
        num_frames: sequence length (``seqLength``).
        gt: ground-truth rows kept for evaluation.
        pred: predicted rows.
        gt_id, pred_id: (N,), (M,) ids relabelled to ``0 .. num_gt_ids-1`` / ``0 .. num_pred_ids-1``.
        num_gt_ids, num_pred_ids: number of distinct ids.
    """

    num_frames: int
    gt: MotTable
    pred: MotTable
    gt_id: np.ndarray
    pred_id: np.ndarray
    num_gt_ids: int
    num_pred_ids: int

    @classmethod
    def from_tables(cls, gt: MotTable, pred: MotTable, num_frames: int) -> SequenceData:
        """Prepare a sequence; rows must already be grouped by frame (as ``read_mot`` returns them).

        >>> gt = MotTable.from_points(np.array([1, 1]), np.array([5, 9]), np.zeros((2, 2)), np.array([1., 0.]))
        >>> d = SequenceData.from_tables(gt, MotTable.empty(), num_frames=1)
        >>> d.num_gt_ids, d.gt_id.tolist()
        (1, [0])
        """
        if np.any(np.diff(gt.frame) < 0) or np.any(np.diff(pred.frame) < 0):
            raise ValueError("rows must be sorted by frame")
        gt = gt.annotated()
        gt_ids, gt_id = unique_inverse(gt.id, int(gt.id.max()) + 1 if len(gt) else 0)
        pred_ids, pred_id = unique_inverse(pred.id, int(pred.id.max()) + 1 if len(pred) else 0)
        return cls(num_frames, gt, pred, gt_id.astype(np.int64), pred_id.astype(np.int64), len(gt_ids), len(pred_ids))

    def frame_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Row offsets per frame, ``(gt_start, pred_start)``, each of length ``num_frames + 2``.

        Rows of frame f are ``start[f] : start[f + 1]`` (frames are 1-based, index 0 is unused).
        """
        edges = np.arange(self.num_frames + 2)
        return np.searchsorted(self.gt.frame, edges), np.searchsorted(self.pred.frame, edges)
