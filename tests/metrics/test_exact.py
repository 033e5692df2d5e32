"""Small cases whose expected values are worked out by hand (as fractions)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from crowdtrack.errors import InputError
from crowdtrack.metrics.evaluate import combine, evaluate_sequence
from crowdtrack.metrics.localisation import localisation_ap
from crowdtrack.types import MotTable


def table(rows: list[tuple[int, int, float, float]], conf: float = 1.0) -> MotTable:
    """Points (frame, id, x, y) as 20 x 20 boxes."""
    a = np.array(rows, dtype=float).reshape(-1, 4)
    t = MotTable.from_points(a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2:], np.full(len(a), conf))
    return t.take(np.argsort(t.frame, kind="stable"))


def test_identical_tracks_score_perfectly() -> None:
    gt = table([(1, 1, 10, 10), (2, 1, 11, 10), (1, 2, 100, 100), (2, 2, 100, 101)])
    r = evaluate_sequence("s", gt, gt, 2)
    assert r.hota.hota0 == 1.0 and r.clear.IDSW == 0 and r.clear.MOTA == 1.0
    assert combine([r]).summary()["T-mAP"] == 100.0


def test_hota_half_association() -> None:
    # One person over 4 frames, predicted as id 1 for two frames then id 2 for two frames.
    # DetA = 1; each pair matches 2 of 4 + 2 - 2 = 4 -> A = 1/2 for every TP; HOTA = sqrt(1/2).
    gt = table([(f, 1, 50, 50) for f in range(1, 5)])
    pred = table([(1, 1, 50, 50), (2, 1, 50, 50), (3, 2, 50, 50), (4, 2, 50, 50)])
    r = evaluate_sequence("s", gt, pred, 4)
    assert r.hota.AssA[0] == pytest.approx(float(Fraction(1, 2)), abs=1e-15)
    assert r.hota.hota0 == pytest.approx(np.sqrt(0.5), abs=1e-15)
    assert r.clear.IDSW == 1 and r.clear.Frag == 0
    assert r.clear.MOTA == pytest.approx(float(Fraction(4 - 0 - 1, 4)))


def test_iou_of_offset_boxes() -> None:
    # dx = 10: a = 10 * 20 = 200, IoU = 200 / (800 - 200) = 1/3 -> LocA(0) = 1/3.
    gt = table([(1, 1, 50, 50)])
    pred = table([(1, 7, 60, 50)])
    r = evaluate_sequence("s", gt, pred, 1)
    assert r.hota.LocA[0] == pytest.approx(float(Fraction(1, 3)), abs=1e-15)
    assert r.hota.hota0 == 1.0  # IoU 1/3 >= 0.05: a match at the paper's alpha


def test_clear_keeps_continuing_match_at_zero_iou() -> None:
    # THRESHOLD 0.0: frame 2's prediction id 1 is 30 px away (IoU 0) but continues the match
    # (score 1000), so id 2 lying on the person is a FP and there is no ID switch.
    gt = table([(1, 1, 50, 50), (2, 1, 50, 50)])
    pred = table([(1, 1, 50, 50), (2, 1, 80, 50), (2, 2, 50, 50)])
    r = evaluate_sequence("s", gt, pred, 2)
    assert (r.clear.TP, r.clear.FP, r.clear.IDSW) == (2, 1, 0)


def test_counting_errors() -> None:
    gt = table([(1, 1, 0, 0), (1, 2, 50, 0)])
    pred = table([(1, 5, 0, 0), (1, 6, 50, 0), (1, 7, 100, 0)])
    a = evaluate_sequence("a", gt, pred, 1)
    b = evaluate_sequence("b", gt, gt, 1)
    s = combine([a, b]).summary()
    assert (s["Tr-MAE"], s["Tr-MAE-std"]) == (0.5, 0.5)
    assert (s["Tr-nMAE"], s["Tr-nMAE-std"]) == (0.25, 0.25)
    assert (s["GT_IDs"], s["IDs"]) == (4, 5)


def test_empty_prediction_and_empty_ground_truth() -> None:
    gt = table([(1, 1, 0, 0)])
    r = evaluate_sequence("s", gt, MotTable.empty(), 1)
    assert r.hota.hota0 == 0.0 and r.ids == 0 and r.clear.FN == 1
    with pytest.raises(InputError, match="no annotated person"):
        evaluate_sequence("s", MotTable.empty(), gt, 1)


def test_track_ap_by_hand() -> None:
    # GT tracks A (frames 1-4) and B (1-4). Prediction p1 (conf .9) follows A for 2 of 4 frames:
    # ov = 2/4 >= .1 -> TP. p2 (conf .8) is far from everything -> FP. Recall 1/2 at precision 1,
    # then 1/2 at 1/2: AP = 1/2 * 1 = 50 %.
    gt = table([(f, 1, 0, 0) for f in range(1, 5)] + [(f, 2, 500, 0) for f in range(1, 5)])
    p1 = table([(1, 1, 0, 0), (2, 1, 0, 0)], conf=0.9)
    p2 = table([(1, 2, 900, 900)], conf=0.8)
    pred = MotTable(*(np.concatenate([getattr(p1, f), getattr(p2, f)]) for f in ("frame", "id", "box", "conf")))
    pred = pred.take(np.argsort(pred.frame, kind="stable"))
    s = combine([evaluate_sequence("s", gt, pred, 4)]).summary()
    assert s["T-AP@10"] == 50.0 and s["T-mAP"] == 50.0


def test_localisation_ap_by_hand() -> None:
    # Two GT points; detections .9 at 3 px from the first, .8 at 12 px from the second, .7 far.
    # At d = 10: TP, FP, FP -> AP = 1/2 * 1 = 50; at d = 15: TP, TP, FP -> AP = 100.
    r = localisation_ap(np.array([1, 1]), np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([1, 1, 1]),
                        np.array([[3.0, 0.0], [112.0, 0.0], [500.0, 500.0]]), np.array([0.9, 0.8, 0.7]),
                        distances=(10.0, 15.0))
    assert r.ap.tolist() == [50.0, 100.0]


def test_zero_iou_continuation_beats_a_perfect_overlap() -> None:
    # Frame 1: the prediction sits on person 1. Frame 2: it sits on person 2 (IoU 1) while person 1
    # moved 20 px away (IoU 0). With THRESHOLD 0.0 the continuation scores 1000 and wins: person 2
    # stays a miss, and there is no switch. (A regression case found by the TrackEval stress test.)
    gt = table([(1, 2, 0, 20), (1, 1, 0, 0), (2, 1, 0, 20), (2, 2, 0, 0)])
    pred = table([(1, 1, 0, 0), (2, 1, 0, 0)])
    r = evaluate_sequence("s", gt, pred, 2)
    assert (r.clear.TP, r.clear.FN, r.clear.FP, r.clear.IDSW) == (2, 2, 0, 0)
