"""Every tracking metric of a set of sequences, per sequence and combined as the paper reports them.

Per sequence: HOTA on 20 x 20 box IoU (the paper's), point HOTA, CLEAR and Identity at the
paper's threshold 0.0, the id counts, and the sequence's share of the pooled trajectory AP.
Combined (``docs/evaluation.md``, "Combining sequences"): HOTA, MOTA, MOTP, IDF1 and point HOTA are plain means over
sequences; ID-SW, GT_IDs and IDs are sums; Tr-MAE and Tr-nMAE are mean and population standard
deviation; T-mAP and T-AP@o pool all sequences' tracks.

Beside the paper's columns (:mod:`crowdtrack.metrics.counting` defines them): the per-frame
count error of the people in view (``Count-MAE``, ``Count-nMAE``, ``Count-bias``: pooled over
all frames of all sequences; ``-seq``: mean of the per-sequence means), the signed unique-count
error (``Tr-bias``: mean over sequences of ``IDs - GT_IDs``; ``Tr-nbias``: of
``(IDs - GT_IDs) / GT_IDs``), and the breakdown of the unique count's error into causes
(:meth:`Results.breakdown`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crowdtrack.errors import InputError, require
from crowdtrack.metrics._data import SequenceData
from crowdtrack.metrics.clear import ClearResult, clear_from_matching, clear_matching
from crowdtrack.metrics.counting import (
    BRIEF_FRAMES,
    DUPLICATE_RADIUS_PX,
    CountBreakdown,
    FrameCounts,
    breakdown_from_matching,
)
from crowdtrack.metrics.hota import HOTAResult, compute_hota
from crowdtrack.metrics.identity import IdentityResult, compute_identity
from crowdtrack.metrics.similarity import PairSet, box_iou_pairs, max_box_side, point_distance_pairs, same_frame_pairs
from crowdtrack.metrics.tmap import (
    DISTANCE_GRID,
    RATIO_THRESHOLDS,
    TRACK_DISTANCE,
    TrackAPResult,
    TrackAPSequence,
    pooled_track_ap,
    track_ap_sequence,
)
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True)
class EvalConfig:
    """How to evaluate; the defaults are the paper's protocol.

    Attributes:
        clear_threshold: TrackEval ``THRESHOLD`` for CLEAR and Identity (paper: 0.0).
        point_tau: zero-similarity distance of point HOTA, px (20, ``docs/evaluation.md``, "Point HOTA").
        tap_grid: also compute T-AP on the whole grid of distances 1..25 px.
        tap_gt_frame_limit: drop ground truth after this frame in T-AP, as the toolkit's
            hard-coded 300 does (None: use each sequence's own length, the right choice).
        brief_frames: the count breakdown's "brief" people: never matched, and annotated in
            fewer frames than this (25: the ``crowdtrack`` preset's confirmation).
        duplicate_radius_px: the count breakdown's "shared" radius, px (10: half a box side).
    """

    clear_threshold: float = 0.0
    point_tau: float = 20.0
    tap_grid: bool = False
    tap_gt_frame_limit: int | None = None
    brief_frames: int = BRIEF_FRAMES
    duplicate_radius_px: float = DUPLICATE_RADIUS_PX

    def __post_init__(self) -> None:
        require(self, ("brief_frames",), lambda v: v >= 1, ">= 1 frame")
        require(self, ("duplicate_radius_px",), lambda v: v > 0, "> 0 px")

    @property
    def tap_distances(self) -> tuple[float, ...]:
        """Distance thresholds of the trajectory AP."""
        return DISTANCE_GRID if self.tap_grid else (TRACK_DISTANCE,)


@dataclass(frozen=True, slots=True, eq=False)
class SequenceResult:
    """All metrics of one sequence.

    Attributes:
        counts: people in view per frame (:class:`crowdtrack.metrics.counting.FrameCounts`).
        breakdown: the unique count's error split into causes
            (:class:`crowdtrack.metrics.counting.CountBreakdown`).
    """

    name: str
    hota: HOTAResult
    point_hota: HOTAResult
    clear: ClearResult
    identity: IdentityResult
    gt_ids: int
    ids: int
    track_ap: TrackAPSequence = field(repr=False)
    counts: FrameCounts = field(repr=False)
    breakdown: CountBreakdown

    @property
    def count_error(self) -> int:
        """``|GT_IDs - IDs|``: the trajectory-count error behind Tr-MAE."""
        return abs(self.gt_ids - self.ids)

    @property
    def signed_count_error(self) -> int:
        """``IDs - GT_IDs``: the unique count's signed error (> 0: over-counting)."""
        return self.ids - self.gt_ids


@dataclass(frozen=True, slots=True, eq=False)
class Results:
    """The paper's columns over a set of sequences, plus our recommended extras."""

    sequences: tuple[SequenceResult, ...]
    track_ap: TrackAPResult

    def _mean(self, values: list[float]) -> float:
        return float(np.mean(values))

    def summary(self) -> dict[str, float | int]:
        """The combined numbers, keyed as in ``crowdtrack eval --json``.

        After the paper's columns and our extras come the count metrics
        (:mod:`crowdtrack.metrics.counting`): ``Count-MAE``, ``Count-nMAE`` and ``Count-bias``
        pooled over all ``Count-frames`` frames of all sequences, the same as means of the
        per-sequence values (``Count-MAE-seq``, ``Count-nMAE-seq``, ``Count-bias-seq``), and the
        unique count's signed error as means over sequences: ``Tr-bias`` of ``IDs - GT_IDs`` and
        ``Tr-nbias`` of ``(IDs - GT_IDs) / GT_IDs`` (Tr-MAE and Tr-nMAE are their absolute values').
        """
        seqs = self.sequences
        err = np.array([s.count_error for s in seqs], dtype=float)
        nerr = err / np.array([s.gt_ids for s in seqs], dtype=float)
        out: dict[str, float | int] = {
            "HOTA": self._mean([s.hota.hota0 for s in seqs]),
            "T-mAP": self.track_ap.t_map,
        }
        for o in RATIO_THRESHOLDS:
            out[f"T-AP@{round(o * 100)}"] = self.track_ap.at(TRACK_DISTANCE, o)
        out.update({
            "IDSW": int(sum(s.clear.IDSW for s in seqs)),
            "Tr-MAE": float(err.mean()),
            "Tr-MAE-std": float(err.std()),
            "Tr-nMAE": float(nerr.mean()),
            "Tr-nMAE-std": float(nerr.std()),
            "MOTA": self._mean([s.clear.MOTA for s in seqs]),
            "MOTP": self._mean([s.clear.MOTP for s in seqs]),
            "IDF1": self._mean([s.identity.IDF1 for s in seqs]),
            "GT_IDs": int(sum(s.gt_ids for s in seqs)),
            "IDs": int(sum(s.ids for s in seqs)),
            "PointHOTA": self._mean([float(np.mean(s.point_hota.HOTA)) for s in seqs]),
        })
        out.update(self._count_summary())
        return out

    def _count_summary(self) -> dict[str, float | int]:
        """The count metrics of :mod:`crowdtrack.metrics.counting`, pooled and per-sequence means."""
        seqs = self.sequences
        error = np.concatenate([s.counts.error for s in seqs])
        relative = np.concatenate([s.counts.relative_error for s in seqs])
        signed = np.array([s.signed_count_error for s in seqs], dtype=float)
        return {
            "Count-MAE": _mean_or_zero(np.abs(error)),
            "Count-nMAE": _mean_or_zero(relative),
            "Count-bias": _mean_or_zero(error),
            "Count-MAE-seq": self._mean([s.counts.mae for s in seqs]),
            "Count-nMAE-seq": self._mean([s.counts.nmae for s in seqs]),
            "Count-bias-seq": self._mean([s.counts.bias for s in seqs]),
            "Count-frames": int(len(error)),
            "Tr-bias": float(signed.mean()),
            "Tr-nbias": float((signed / np.array([s.gt_ids for s in seqs], dtype=float)).mean()),
        }

    def breakdown(self) -> CountBreakdown:
        """The unique count's breakdown into causes, summed over the sequences."""
        return sum((s.breakdown for s in self.sequences), CountBreakdown.zero())


def _mean_or_zero(values: np.ndarray) -> float:
    """Mean of the values, 0 for none (sequences of no frame)."""
    return float(values.mean()) if len(values) else 0.0


def evaluate_sequence(name: str, gt: MotTable, pred: MotTable, num_frames: int,
                      config: EvalConfig = EvalConfig()) -> SequenceResult:
    """Every metric of one sequence (rows frame-sorted, as ``read_mot`` returns them).

    Raises:
        InputError: when the ground truth holds no person (Tr-nMAE would divide by zero).
    """
    data = SequenceData.from_tables(gt, pred, num_frames)
    if data.num_gt_ids == 0:
        raise InputError(name, "ground truth has no annotated person (Tr-nMAE divides by the number of GT ids)")
    # One search serves every metric: a square window that holds the overlapping boxes, the points
    # within tau and the "shared" radius, and the toolkit's box centres within T-AP's distance (they
    # sit (w - 1) / 2 from x, half a pixel from the centres searched here, hence the margin of 1 px).
    gt_xy, pred_xy = data.gt.xy, data.pred.xy
    window = max(max_box_side(data.gt.box, data.pred.box), config.point_tau, max(config.tap_distances) + 1.0,
                 config.duplicate_radius_px)
    candidates = same_frame_pairs(data.gt.frame, gt_xy, data.pred.frame, pred_xy, radius=window, p=np.inf)
    iou = box_iou_pairs(data.gt.frame, data.gt.box, data.pred.frame, data.pred.box, candidates)
    # One distance computation serves point HOTA (pairs closer than tau, with the arithmetic of
    # point_similarity_pairs) and the count breakdown (pairs within its "shared" radius).
    g, k, dist = point_distance_pairs(data.gt.frame, gt_xy, data.pred.frame, pred_xy,
                                      max(config.point_tau, config.duplicate_radius_px), candidates)
    point_sim = np.maximum(0, 1 - dist / config.point_tau)
    point = PairSet(g, k, point_sim).take(point_sim > 0)
    near = dist <= config.duplicate_radius_px
    match, match_sim = clear_matching(data, iou, config.clear_threshold)
    return SequenceResult(
        name=name,
        hota=compute_hota(data, iou),
        point_hota=compute_hota(data, point),
        clear=_clear(data, match, match_sim),
        identity=compute_identity(data, iou, config.clear_threshold),
        gt_ids=data.num_gt_ids,
        ids=data.num_pred_ids,
        track_ap=track_ap_sequence(data.gt, data.pred, num_frames, config.tap_distances,
                                   RATIO_THRESHOLDS, config.tap_gt_frame_limit, candidates),
        counts=FrameCounts.from_data(data),
        breakdown=breakdown_from_matching(data, match, (g[near], k[near]), config.brief_frames),
    )


def _clear(data: SequenceData, match: np.ndarray, match_sim: np.ndarray) -> ClearResult:
    """CLEAR from its matching; with no predicted row every person is missed (TrackEval's early exit)."""
    if len(data.pred) == 0:  # ref: trackeval/metrics/clear.py:42-50
        return ClearResult(0, len(data.gt), 0, 0, 0, 0, data.num_gt_ids, 0, 0.0)
    return clear_from_matching(data, match, match_sim)


def combine(results: list[SequenceResult], config: EvalConfig = EvalConfig()) -> Results:
    """Combine per-sequence results in the given (sequence-list) order."""
    if not results:
        raise ValueError("no sequence to combine")
    tap = pooled_track_ap([r.track_ap for r in results], config.tap_distances, RATIO_THRESHOLDS)
    return Results(tuple(results), tap)
