"""Properties every metric must have, on random scenes (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.metrics.evaluate import combine, evaluate_sequence
from crowdtrack.metrics.similarity import same_frame_pairs
from crowdtrack.types import MotTable
from tests.metrics.test_reference import scenes

#: Scenes whose ground truth holds at least one person (the evaluation refuses the others).
populated = scenes().filter(lambda scene: len(scene[0]) > 0)


@settings(max_examples=60, deadline=None)
@given(populated)
def test_ground_truth_against_itself_is_perfect(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, _, n = scene
    r = evaluate_sequence("s", gt, gt, n)
    s = combine([r]).summary()
    assert r.hota.hota0 == 1.0 and s["IDSW"] == 0 and s["Tr-MAE"] == 0
    # The toolkit's greedy T-AP can only pair a track with itself when no other person stays
    # within its 25 px: two people walking together are interchangeable to it.
    i, j = same_frame_pairs(gt.frame, gt.xy, gt.frame, gt.xy, radius=25.0)
    if np.all(i == j):
        assert s["T-mAP"] == 100.0


@settings(max_examples=60, deadline=None)
@given(populated, st.randoms(use_true_random=False))
def test_relabelling_predicted_ids_changes_nothing(scene: tuple[MotTable, MotTable, int], rnd) -> None:  # noqa: ANN001
    gt, pred, n = scene
    ids = np.unique(pred.id)
    new = np.array(rnd.sample(range(1, 10_000), len(ids)), dtype=np.int64)
    relabelled = MotTable(pred.frame, new[np.searchsorted(ids, pred.id)], pred.box, pred.conf)
    a = combine([evaluate_sequence("s", gt, pred, n)]).summary()
    b = combine([evaluate_sequence("s", gt, relabelled, n)]).summary()
    for key in ("HOTA", "IDSW", "MOTA", "IDF1", "PointHOTA", "Tr-MAE"):
        assert abs(a[key] - b[key]) <= 1e-12, key


@settings(max_examples=60, deadline=None)
@given(populated)
def test_fractions_stay_in_unit_interval(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, pred, n = scene
    r = evaluate_sequence("s", gt, pred, n)
    for curve in (r.hota.HOTA, r.hota.DetA, r.hota.AssA, r.hota.LocA, r.point_hota.HOTA):
        assert np.all((curve >= 0) & (curve <= 1 + 1e-12))
    assert 0 <= r.identity.IDF1 <= 1 and r.clear.MOTA <= 1
    s = combine([r]).summary()
    assert 0 <= s["T-mAP"] <= 100 and 0 <= s["Tr-nMAE"]


@settings(max_examples=60, deadline=None)
@given(populated, st.integers(1, 6), st.floats(0.0, 1.0))
def test_adding_a_false_track_never_raises_tmap(scene: tuple[MotTable, MotTable, int], length: int,
                                                conf: float) -> None:
    gt, pred, n = scene
    frames = np.arange(1, min(length, n) + 1)
    fake = MotTable.from_points(frames, np.full(len(frames), 99_999), np.full((len(frames), 2), 5000.0),
                                np.full(len(frames), conf))
    both = MotTable(*(np.concatenate([getattr(pred, f), getattr(fake, f)]) for f in ("frame", "id", "box", "conf")))
    both = both.take(np.argsort(both.frame, kind="stable"))
    before = combine([evaluate_sequence("s", gt, pred, n)]).summary()
    after = combine([evaluate_sequence("s", gt, both, n)]).summary()
    assert after["T-mAP"] <= before["T-mAP"] + 1e-9
    assert after["T-AP@10"] <= before["T-AP@10"] + 1e-9
