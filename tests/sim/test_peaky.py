"""The peaky (density-map) detector model: each knob moves what it claims to, in the direction it claims."""

from __future__ import annotations

from contextlib import nullcontext as does_not_raise
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

from crowdtrack.errors import ConfigError
from crowdtrack.sim.detections import DetectionNoise, noise_preset, simulate_detections
from crowdtrack.sim.peaky import PeakyModel, ar1_jitter, merge_groups, simulate_peaky
from crowdtrack.types import MotTable

#: The peaky model with nothing on: every person found, exactly, once.
EXACT = PeakyModel(miss_rate=0.0, hard_fraction=0.0, jitter_px=0.0, duplicate_rate=0.0, merge_px=0.0,
                   burst_fp_ratio=0.0, transient_fp_ratio=0.0)


def _spread(n: int = 300, frames: int = 200, seed: int = 3) -> MotTable:
    """People standing at least 40 px apart (a jittered grid), every frame."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2)[:n] * 50.0
    xy = grid + rng.uniform(-5, 5, (n, 2))
    return MotTable.from_points(np.repeat(np.arange(1, frames + 1), n), np.tile(np.arange(1, n + 1), frames),
                                np.tile(xy, (frames, 1)), np.ones(n * frames))


def _second_detection(gt: MotTable, det: MotTable, radius: float = 6.0) -> np.ndarray:
    """(N,) bool per ground-truth row: at least two detections of its frame within ``radius`` px."""
    big = 1e6
    tree = cKDTree(np.column_stack([det.xy, det.frame * big]))
    count = tree.query_ball_point(np.column_stack([gt.xy, gt.frame * big]), radius, return_length=True)
    return np.asarray(count) >= 2


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_the_share_of_people_with_a_second_peak_matches_its_setting(rate: float) -> None:
    gt = _spread()
    model = replace(EXACT, jitter_px=0.5, duplicate_rate=rate, duplicate_burst=10.0)
    doubled = _second_detection(gt, simulate_peaky(gt, 200, model, np.random.default_rng(0)))
    # runs of about 10 frames: some 300 x 200 / 10 / (1 - rate) independent runs, standard error below 0.01
    assert doubled.mean() == pytest.approx(rate, abs=0.02)
    classic = simulate_detections(gt, 200, DetectionNoise(miss_rate=0.0, hard_fraction=0.0, jitter_px=0.5,
                                                          static_fp_ratio=0.0, transient_fp_ratio=0.0),
                                  np.random.default_rng(0))
    assert _second_detection(gt, classic).mean() == 0.0


def test_second_peaks_persist_over_runs_at_a_fixed_offset() -> None:
    gt = _spread(frames=300)
    model = replace(EXACT, duplicate_rate=0.2, duplicate_burst=12.0, duplicate_min_px=3.0, duplicate_max_px=5.0)
    det = simulate_peaky(gt, 300, model, np.random.default_rng(1))
    doubled = _second_detection(gt, det).reshape(300, -1)
    runs = [len(r) for col in doubled.T for r in np.split(col, np.flatnonzero(np.diff(col)) + 1) if r[0]]
    assert np.mean(runs) == pytest.approx(12.0, rel=0.1)
    extra = ~np.isin(det.xy.round(6).view([("x", float), ("y", float)]).ravel(),
                     gt.xy.round(6).view([("x", float), ("y", float)]).ravel())
    dist, nearest = cKDTree(gt.xy[:300]).query(det.xy[extra])
    assert dist.min() >= 3.0 - 1e-9 and dist.max() <= 5.0 + 1e-9
    offsets = det.xy[extra] - gt.xy[:300][nearest]
    per_person = np.unique(np.column_stack([nearest, offsets.round(6)]), axis=0)
    assert len(per_person) == len(np.unique(nearest))  # one offset per person, whatever the run
    assert np.all(det.conf[extra] <= model.duplicate_conf_scale)


def test_people_closer_than_merge_px_give_one_peak_between_them() -> None:
    # frame 1: a pair 3 px apart and a pair 5 px apart; merge_px = 4
    gt = MotTable.from_points(np.ones(4, int), np.arange(1, 5),
                              np.array([[100.0, 100], [103, 100], [300, 300], [305, 300]]), np.ones(4))
    det = simulate_peaky(gt, 1, replace(EXACT, merge_px=4.0), np.random.default_rng(0))
    got = det.xy[np.lexsort((det.xy[:, 1], det.xy[:, 0]))]
    np.testing.assert_allclose(got, [[101.5, 100], [300, 300], [305, 300]])


def test_merge_groups_chain_close_pairs_within_a_frame_only() -> None:
    frame = np.array([1, 1, 1, 1, 2, 2])
    xy = np.array([[0.0, 0], [3, 0], [6, 0], [50, 0], [0, 0], [3, 0]])
    group = merge_groups(frame, xy, 4.0)
    assert group[0] == group[1] == group[2] != group[3]
    assert group[4] == group[5] != group[0]


def test_merging_takes_the_close_people_of_a_real_looking_crowd() -> None:
    rng = np.random.default_rng(5)
    n = 400
    xy = rng.uniform(0, 300, (n, 2))  # dense: many people within 4 px of another
    gt = MotTable.from_points(np.ones(n, int), np.arange(1, n + 1), xy, np.ones(n))
    det = simulate_peaky(gt, 1, replace(EXACT, merge_px=4.0), np.random.default_rng(0))
    close = cKDTree(xy).query(xy, k=2)[0][:, 1] <= 4.0
    assert close.sum() > 20
    assert len(det) == n - close.sum() + len(np.unique(merge_groups(np.ones(n, int), xy, 4.0)[close]))
    assert cKDTree(det.xy).query(det.xy, k=2)[0][:, 1].min() > 1.0  # no two peaks on top of each other


def test_jitter_is_correlated_in_time() -> None:
    gt = _spread(200, 300)
    det = simulate_peaky(gt, 300, replace(EXACT, jitter_px=2.0, jitter_corr=0.9), np.random.default_rng(2))
    error = (det.xy - gt.xy).reshape(300, 200, 2)
    lag1 = np.mean(error[1:] * error[:-1]) / np.mean(error**2)
    assert lag1 == pytest.approx(0.9, abs=0.02)
    assert error.std() == pytest.approx(2.0, rel=0.05)
    classic = simulate_detections(gt, 300, DetectionNoise(miss_rate=0.0, hard_fraction=0.0, jitter_px=2.0,
                                                          static_fp_ratio=0.0, transient_fp_ratio=0.0),
                                  np.random.default_rng(2))
    error = (classic.xy - gt.xy).reshape(300, 200, 2)
    assert abs(np.mean(error[1:] * error[:-1]) / np.mean(error**2)) < 0.02


def test_ar1_jitter_across_annotation_gaps() -> None:
    # one person seen in frames 1 and 11: the offsets keep corr^10 of each other
    person, frame = np.zeros(2, int), np.array([1, 11])
    e = np.stack([ar1_jitter(person, frame, 1, 1.0, 0.8, np.random.default_rng(s)) for s in range(4000)])
    assert np.corrcoef(e[:, 0, 0], e[:, 1, 0])[0, 1] == pytest.approx(0.8**10, abs=0.04)
    assert e.std() == pytest.approx(1.0, rel=0.05)


def _false_positives(gt: MotTable, det: MotTable) -> MotTable:
    near = cKDTree(np.column_stack([gt.xy, gt.frame * 1e6])).query(np.column_stack([det.xy, det.frame * 1e6]))[0]
    return det.take(near > 1e-6)


def test_textured_ground_fires_in_bursts_of_clustered_spots() -> None:
    gt = _spread(200, 400)
    model = replace(EXACT, burst_fp_ratio=0.2, burst_spots=6, burst_radius_px=25.0, burst_rate=0.1,
                    burst_frames=5.0, burst_fire_rate=0.8)
    fp = _false_positives(gt, simulate_peaky(gt, 400, model, np.random.default_rng(4)))
    per_frame = np.bincount(fp.frame, minlength=401)[1:]
    assert per_frame.mean() / 200 == pytest.approx(0.2, rel=0.2)  # burst_fp_ratio per person in view
    lag1 = np.corrcoef(per_frame[1:], per_frame[:-1])[0, 1]
    assert lag1 > 0.5  # a region stays on for about 5 frames: a frame's count predicts the next's
    together = cKDTree(np.column_stack([fp.xy, fp.frame * 1e6])).query(np.column_stack([fp.xy, fp.frame * 1e6]),
                                                                       k=2)[0][:, 1]
    assert np.mean(together <= 50.0) > 0.9  # each spot fires beside another of its cluster
    transient = _false_positives(gt, simulate_peaky(gt, 400, replace(EXACT, transient_fp_ratio=0.2),
                                                    np.random.default_rng(4)))
    per_frame = np.bincount(transient.frame, minlength=401)[1:]
    assert abs(np.corrcoef(per_frame[1:], per_frame[:-1])[0, 1]) < 0.15


def test_textured_ground_is_fixed_in_the_scene() -> None:
    scene = np.random.default_rng(7).uniform(200, 800, (80, 2))
    rows, shift = [], np.zeros(2)
    for _ in range(60):
        rows.append(scene + shift)
        shift = shift + np.array([3.0, -1.0])  # the camera pans
    gt = MotTable.from_points(np.repeat(np.arange(1, 61), 80), np.tile(np.arange(1, 81), 60), np.concatenate(rows),
                              np.ones(80 * 60))
    model = replace(EXACT, burst_fp_ratio=0.3, burst_spots=4, burst_rate=0.3, burst_fire_rate=1.0)
    fp = _false_positives(gt, simulate_peaky(gt, 60, model, np.random.default_rng(6)))
    back = fp.xy - (fp.frame[:, None] - 1) * np.array([3.0, -1.0])  # where frame 1 saw each spot
    places = np.unique(back.round(3), axis=0)
    n_regions = int(round(0.3 * 80 / (4 * 0.3 * 1.0)))
    assert len(fp) > 100 and len(places) <= n_regions * 4


def test_same_seed_same_detections() -> None:
    gt = _spread(100, 40)
    a = simulate_peaky(gt, 40, noise_preset("dronecrowd-peaky"), np.random.default_rng(3))
    b = simulate_detections(gt, 40, noise_preset("dronecrowd-peaky"), np.random.default_rng(3))
    np.testing.assert_array_equal(a.box, b.box)
    np.testing.assert_array_equal(a.conf, b.conf)
    c = simulate_peaky(gt, 40, noise_preset("dronecrowd-peaky"), np.random.default_rng(4))
    assert len(a) != len(c) or not np.array_equal(a.box, c.box)


def test_empty_ground_truth_one_person_and_frames_without_people() -> None:
    model = noise_preset("upcount-peaky")
    assert len(simulate_peaky(MotTable.empty(), 10, model, np.random.default_rng(0))) == 0
    one = MotTable.from_points(np.arange(1, 51), np.ones(50, int), np.full((50, 2), 100.0), np.ones(50))
    det = simulate_peaky(one, 50, model, np.random.default_rng(0))
    assert 0 < len(det) and det.frame.max() <= 50
    # 20 people standing in frames 1-10 and 21-30 of 40; nobody in 11-20 and 31-40
    f = np.concatenate([np.repeat(np.arange(1, 11), 20), np.repeat(np.arange(21, 31), 20)])
    xy = np.tile(np.random.default_rng(1).uniform(0, 300, (20, 2)), (20, 1))
    gt = MotTable.from_points(f, np.tile(np.arange(1, 21), 20), xy, np.ones(len(f)))
    det = simulate_peaky(gt, 40, replace(model, burst_fp_ratio=0.0, transient_fp_ratio=1.0), np.random.default_rng(2))
    assert len(det) > 0 and not np.any((det.frame > 10) & (det.frame <= 20)) and det.frame.max() <= 30
    # textured ground fires whether or not anyone is there, but never beyond the sequence
    det = simulate_peaky(gt, 40, replace(model, burst_fp_ratio=1.0, burst_rate=0.5), np.random.default_rng(2))
    assert np.any((det.frame > 10) & (det.frame <= 20)) and det.frame.max() <= 40


@pytest.mark.parametrize(("change", "expectation"), [
    pytest.param({}, does_not_raise(), id="defaults"),
    pytest.param({"jitter_corr": 1.0}, pytest.raises(ConfigError, match="jitter_corr"), id="corr-1"),
    pytest.param({"jitter_corr": 0.0}, does_not_raise(), id="white-jitter"),
    pytest.param({"duplicate_rate": -0.1}, pytest.raises(ConfigError, match="duplicate_rate"), id="dup-rate"),
    pytest.param({"duplicate_burst": 0.0}, pytest.raises(ConfigError, match="duplicate_burst"), id="dup-burst"),
    pytest.param({"duplicate_min_px": 8.0, "duplicate_max_px": 4.0},
                 pytest.raises(ConfigError, match="duplicate_max_px"), id="dup-range"),
    pytest.param({"merge_px": -1.0}, pytest.raises(ConfigError, match="merge_px"), id="merge"),
    pytest.param({"burst_spots": 0}, pytest.raises(ConfigError, match="burst_spots"), id="spots-0"),
    pytest.param({"burst_spots": 2.5}, pytest.raises(ConfigError, match="burst_spots"), id="spots-fraction"),
    pytest.param({"burst_fire_rate": 1.0}, does_not_raise(), id="fire-always"),
    pytest.param({"burst_rate": 1.0}, pytest.raises(ConfigError, match="burst_rate"), id="always-on"),
    pytest.param({"false_conf": (2.0,)}, pytest.raises(ConfigError, match="false_conf"), id="beta-one-number"),
])
def test_configuration_ranges(change: dict[str, Any], expectation: Any) -> None:
    with expectation:
        PeakyModel(**change)
