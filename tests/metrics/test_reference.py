"""Cross-checks against the reference tools: PyPI trackeval 1.3.0, motmetrics, literal toolkit ports."""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from crowdtrack.io.mot import write_mot
from crowdtrack.io.sequences import read_gt_sequence
from crowdtrack.metrics.evaluate import combine, evaluate_sequence
from crowdtrack.metrics.localisation import localisation_ap
from crowdtrack.sim.perturb import PerturbConfig, perturb_tracks
from crowdtrack.types import MotTable
from tests.helpers import literal

trackeval = pytest.importorskip("trackeval")
pytestmark = pytest.mark.reference


def _trackeval_data(gt: MotTable, pred: MotTable, num_frames: int, point_tau: float | None = None) -> dict:
    """TrackEval's per-sequence input, built exactly as MotChallenge2DBox does (DO_PREPROC False)."""
    from trackeval.datasets._base_dataset import _BaseDataset

    _, gt_inv = np.unique(gt.id, return_inverse=True)
    _, pr_inv = np.unique(pred.id, return_inverse=True)
    data = {"gt_ids": [], "tracker_ids": [], "similarity_scores": [], "num_timesteps": num_frames,
            "num_gt_ids": len(np.unique(gt.id)), "num_tracker_ids": len(np.unique(pred.id)),
            "num_gt_dets": len(gt), "num_tracker_dets": len(pred)}
    for t in range(1, num_frames + 1):
        g, k = gt.frame == t, pred.frame == t
        data["gt_ids"].append(gt_inv[g])
        data["tracker_ids"].append(pr_inv[k])
        if point_tau is None:
            sim = _BaseDataset._calculate_box_ious(gt.box[g], pred.box[k], box_format="xywh")
        else:
            sim = _BaseDataset._calculate_euclidean_similarity(gt.xy[g], pred.xy[k], zero_distance=point_tau)
        data["similarity_scores"].append(sim)
    return data


def _reference(gt: MotTable, pred: MotTable, num_frames: int) -> dict:
    cfg = {"THRESHOLD": 0.0, "PRINT_CONFIG": False}
    data = _trackeval_data(gt, pred, num_frames)
    with contextlib.redirect_stdout(io.StringIO()):
        hota = trackeval.metrics.HOTA().eval_sequence(data)
        clear = trackeval.metrics.CLEAR(cfg).eval_sequence(data)
        ident = trackeval.metrics.Identity(cfg).eval_sequence(data)
        point = trackeval.metrics.HOTA().eval_sequence(_trackeval_data(gt, pred, num_frames, point_tau=20.0))
    return {"hota": hota, "clear": clear, "identity": ident, "point": point}


def _assert_same(ours, ref) -> None:  # noqa: ANN001
    h, c, i = ref["hota"], ref["clear"], ref["identity"]
    for field in ("HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr"):
        np.testing.assert_allclose(getattr(ours.hota, field), h[field], rtol=0, atol=1e-9, err_msg=field)
    np.testing.assert_array_equal(ours.hota.TP, h["HOTA_TP"])
    np.testing.assert_allclose(ours.point_hota.HOTA, ref["point"]["HOTA"], rtol=0, atol=1e-9)
    got = (ours.clear.TP, ours.clear.FN, ours.clear.FP, ours.clear.IDSW, ours.clear.MT, ours.clear.PT, ours.clear.ML,
           ours.clear.Frag)
    want = tuple(int(c[k]) for k in ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag"))
    assert got == want
    assert ours.clear.MOTA == pytest.approx(c["MOTA"], abs=1e-12)
    assert ours.clear.MOTP == pytest.approx(c["MOTP"], abs=1e-9)
    assert (ours.identity.IDTP, ours.identity.IDFN, ours.identity.IDFP) == (i["IDTP"], i["IDFN"], i["IDFP"])


@st.composite
def scenes(draw: st.DrawFn) -> tuple[MotTable, MotTable, int]:
    """Small crowded scenes on an integer grid: ties and near-ties are frequent."""
    n_frames = draw(st.integers(1, 6))

    def rows(max_ids: int, conf: bool) -> MotTable:
        n = draw(st.integers(0, 25))
        frame = draw(st.lists(st.integers(1, n_frames), min_size=n, max_size=n))
        ids = draw(st.lists(st.integers(1, max_ids), min_size=n, max_size=n))
        xy = draw(st.lists(st.tuples(st.integers(0, 60), st.integers(0, 60)), min_size=n, max_size=n))
        c = draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n)) if conf else [1.0] * n
        t = MotTable.from_points(np.array(frame, dtype=np.int64), np.array(ids, dtype=np.int64),
                                 np.array(xy, dtype=float).reshape(-1, 2), np.array(c, dtype=float))
        t = t.take(~t.duplicate_mask())
        return t.take(np.argsort(t.frame, kind="stable"))

    return rows(6, conf=False), rows(8, conf=True), n_frames


#: Random scenes per run; raise it for a stress run (``CROWDTRACK_PARITY_EXAMPLES=4000 pytest -k random``).
PARITY_EXAMPLES = int(os.environ.get("CROWDTRACK_PARITY_EXAMPLES", "300"))


@settings(max_examples=PARITY_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_matches_trackeval_on_random_scenes(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, pred, n = scene
    assume(len(gt) > 0)  # the evaluation refuses ground truth without a person
    _assert_same(evaluate_sequence("s", gt, pred, n), _reference(gt, pred, n))


def test_matches_trackeval_in_frames_of_more_than_1000_people() -> None:
    # From 1000 rows on, the continuation bonus no longer outweighs every IoU sum: such frames
    # take the whole-frame solve instead of the forced continuations.
    rng = np.random.default_rng(11)
    n_people, n_frames = 1100, 4
    start = np.stack(np.meshgrid(np.arange(44) * 14.0, np.arange(25) * 14.0), -1).reshape(-1, 2)
    frame = np.repeat(np.arange(1, n_frames + 1), n_people)
    xy = np.concatenate([start + rng.normal(0, 1.5, start.shape) * t for t in range(n_frames)])
    gt = MotTable.from_points(frame, np.tile(np.arange(1, n_people + 1), n_frames), np.round(xy), np.ones(len(xy)))
    pred = perturb_tracks(gt, n_frames, PerturbConfig(swap_rate=0.05, miss_rate=0.05), rng)
    _assert_same(evaluate_sequence("crowd", gt, pred, n_frames), _reference(gt, pred, n_frames))


@pytest.mark.parametrize(("dataset", "seq"), [("dronecrowd", "070"), ("dronecrowd", "103"),
                                              ("upcount-track", "0035"), ("upcount-track", "0048")])
def test_matches_trackeval_on_perturbed_real_ground_truth(shared_gt: Path, dataset: str, seq: str) -> None:
    g = read_gt_sequence(shared_gt / dataset, seq)
    pred = perturb_tracks(g.table, g.info.length, PerturbConfig(swap_rate=0.01, fragment_rate=0.01),
                          np.random.default_rng(7))
    _assert_same(evaluate_sequence(seq, g.table, pred, g.info.length), _reference(g.table, pred, g.info.length))


def test_end_to_end_files_match_trackeval_evaluator(shared_gt: Path, tmp_path: Path) -> None:
    from crowdtrack.jobs.evaluate import evaluate
    from tests.helpers.reference import run_trackeval

    gt_dir = shared_gt / "upcount-track"
    names = ["0035", "0048"]
    rng = np.random.default_rng(3)
    for n in names:
        g = read_gt_sequence(gt_dir, n)
        write_mot(tmp_path / "pred" / f"{n}.txt", perturb_tracks(g.table, g.info.length, PerturbConfig(), rng))
    seqmap = tmp_path / "map.txt"
    seqmap.write_text("name\n" + "\n".join(names) + "\n")
    ours = evaluate(gt_dir, tmp_path / "pred", seqmap=seqmap)
    ref = run_trackeval(gt_dir, tmp_path / "pred", names, tmp_path)
    summary = ours.summary()
    assert summary["HOTA"] == pytest.approx(np.mean([ref[n]["HOTA(0)"] for n in names]), abs=1e-9)
    assert summary["IDSW"] == sum(ref[n]["IDSW"] for n in names)
    assert summary["MOTA"] == pytest.approx(np.mean([ref[n]["MOTA"] for n in names]), abs=1e-12)
    assert summary["IDF1"] == pytest.approx(np.mean([ref[n]["IDF1"] for n in names]), abs=1e-12)
    assert (summary["GT_IDs"], summary["IDs"]) == (sum(ref[n]["GT_IDs"] for n in names),
                                                   sum(ref[n]["IDs"] for n in names))


def test_track_ap_matches_literal_toolkit_port(shared_gt: Path) -> None:
    videos = []
    rng = np.random.default_rng(5)
    for n in ("070", "103"):
        g = read_gt_sequence(shared_gt / "dronecrowd", n)
        pred = perturb_tracks(g.table.take(g.table.frame <= 60), 60, PerturbConfig(false_track_ratio=0.3), rng)
        videos.append((g.table.take(g.table.frame <= 60), pred, 60))
    res = combine([evaluate_sequence(str(i), gt, pr, n) for i, (gt, pr, n) in enumerate(videos)])
    for o in (0.10, 0.15, 0.20):
        want = literal.track_ap([(gt, pr) for gt, pr, _ in videos], 25.0, o)
        assert res.track_ap.at(25.0, o) == pytest.approx(want, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(scenes())
def test_localisation_matches_literal_port(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, det, n = scene
    assume(len(gt) > 0)
    res = localisation_ap(gt.frame, gt.xy, det.frame, det.xy, det.conf, distances=(5.0, 10.0, 25.0))
    frames = [(gt.xy[gt.frame == f], det.xy[det.frame == f], det.conf[det.frame == f]) for f in range(1, n + 1)]
    for d, ap in zip((5.0, 10.0, 25.0), res.ap, strict=True):
        assert ap == pytest.approx(literal.loc_ap(frames, d), abs=1e-9)


def test_motmetrics_agrees_at_threshold_half(shared_gt: Path) -> None:
    """At IoU 0.5 the matching counts and IDF1 of TrackEval follow py-motmetrics; so must ours.

    (ID switches are defined differently: motmetrics does not count a switch back to an id
    seen before the previous match, TrackEval does; the TrackEval tests above pin ours.)
    """
    mm = pytest.importorskip("motmetrics")
    from crowdtrack.metrics._data import SequenceData
    from crowdtrack.metrics.clear import compute_clear
    from crowdtrack.metrics.identity import compute_identity
    from crowdtrack.metrics.similarity import box_iou, box_iou_pairs

    g = read_gt_sequence(shared_gt / "dronecrowd", "070")
    gt = g.table.take(g.table.frame <= 100)
    pred = perturb_tracks(gt, 100, PerturbConfig(jitter_px=3.0), np.random.default_rng(11))
    data = SequenceData.from_tables(gt, pred, 100)
    pairs = box_iou_pairs(data.gt.frame, data.gt.box, data.pred.frame, data.pred.box)
    ours, ours_id = compute_clear(data, pairs, 0.5), compute_identity(data, pairs, 0.5)
    acc = mm.MOTAccumulator(auto_id=True)
    for f in range(1, 101):
        gs, ps = gt.frame == f, pred.frame == f
        a, b = gt.box[gs], pred.box[ps]  # motmetrics' iou_matrix needs numpy < 2: same formula here
        ga, pb = np.repeat(a, len(b), axis=0), np.tile(b, (len(a), 1))
        dist = (1.0 - box_iou(ga, pb)).reshape(len(a), len(b))
        dist[dist > 0.5] = np.nan
        acc.update(gt.id[gs].tolist(), pred.id[ps].tolist(), dist)
    summary = mm.metrics.create().compute(acc, metrics=["idf1", "num_false_positives", "num_misses"])
    # CLEAR's FP/FN differ by one match here (motmetrics keeps previous matches by distance
    # validity, TrackEval by its 1000 bonus); the identity matching is the same problem in both.
    assert abs(ours.FP - int(summary["num_false_positives"].iloc[0])) <= 1
    assert ours_id.IDF1 == pytest.approx(float(summary["idf1"].iloc[0]), abs=1e-12)


def test_track_ap_frame_limit_matches_literal_port(shared_gt: Path) -> None:
    """The toolkit's hard-coded frame limit drops later ground truth but keeps every prediction."""
    from crowdtrack.metrics.evaluate import EvalConfig

    g = read_gt_sequence(shared_gt / "dronecrowd", "103")
    gt = g.table.take(g.table.frame <= 80)
    pred = perturb_tracks(gt, 80, PerturbConfig(false_track_ratio=0.3), np.random.default_rng(2))
    config = EvalConfig(tap_gt_frame_limit=40)
    res = combine([evaluate_sequence("103", gt, pred, 80, config)], config)
    want = literal.track_ap([(gt.take(gt.frame <= 40), pred)], 25.0, 0.10)
    assert res.track_ap.at(25.0, 0.10) == pytest.approx(want, abs=1e-9)
