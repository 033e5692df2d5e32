"""The crowding detector model: each knob moves what it claims to, in the direction it claims."""

from __future__ import annotations

from contextlib import nullcontext as does_not_raise
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from scipy.stats import beta

from crowdtrack.errors import ConfigError
from crowdtrack.sim.crowding import CrowdingModel, crowding, simulate_crowding
from crowdtrack.sim.detections import DetectionNoise, noise_preset, simulate_detections
from crowdtrack.types import MotTable

#: The crowding model with nothing but its misses: every detection is a person's exact point.
EXACT = CrowdingModel(jitter_px=0.0, crowd_jitter_px=0.0, ghost_ratio=0.0, background_fp_ratio=0.0,
                      occluder_cover=0.0)
CLASSIC_EXACT = DetectionNoise(jitter_px=0.0, static_fp_ratio=0.0, transient_fp_ratio=0.0)


def _standing(frames: int = 200) -> MotTable:
    """150 people packed in a 120 px square (about 29 neighbours within 30 px each) and 150 spread over 3000 px."""
    rng = np.random.default_rng(3)
    xy = np.concatenate([rng.uniform(1000, 1120, (150, 2)), rng.uniform(0, 3000, (150, 2))])
    n = len(xy)
    return MotTable.from_points(np.repeat(np.arange(1, frames + 1), n), np.tile(np.arange(1, n + 1), frames),
                                np.tile(xy, (frames, 1)), np.ones(n * frames))


def _sorted(gt: MotTable) -> MotTable:
    return gt.take(np.argsort(gt.frame, kind="stable"))


def _key(frame: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return frame * 10**10 + np.round(xy[:, 0] * 16).astype(np.int64) * 10**5 + np.round(xy[:, 1] * 16).astype(np.int64)


def _found(gt: MotTable, det: MotTable) -> np.ndarray:
    """(N,) bool per row of ``gt``: a detection sits exactly on its point."""
    return np.isin(_key(gt.frame, gt.xy), _key(det.frame, det.xy))


def _density_deciles(gt: MotTable, radius: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    c = crowding(gt.frame, gt.xy, CrowdingModel(density_radius_px=radius, crowd_neighbours=1e9))
    order = np.argsort(c, kind="stable")
    return order[: len(c) // 10], order[-(len(c) // 10):]


def test_recall_falls_with_density_in_the_crowding_model_only() -> None:
    gt = _sorted(_standing())
    sparse, dense = _density_deciles(gt)
    found = _found(gt, simulate_crowding(gt, 200, EXACT, np.random.default_rng(0)))
    # sparse: 1 - (0.9 x 0.15 + 0.1 x 0.6) = 0.805; dense (c = 1): 0.805 x (1 - 0.4) = 0.483
    assert found[sparse].mean() - found[dense].mean() > 0.25
    classic = _found(gt, simulate_detections(gt, 200, CLASSIC_EXACT, np.random.default_rng(0)))
    assert abs(classic[sparse].mean() - classic[dense].mean()) < 0.05


def test_localisation_error_grows_with_density() -> None:
    gt = _sorted(_standing())
    model = replace(EXACT, miss_rate=0.0, hard_fraction=0.0, crowd_miss_rate=0.0, jitter_px=1.0, crowd_jitter_px=1.5)
    det = simulate_crowding(gt, 200, model, np.random.default_rng(1))
    assert len(det) == len(gt)  # nobody missed and no false positives: the rows line up
    error = det.xy - gt.xy
    sparse, dense = _density_deciles(gt)
    assert error[sparse].std() == pytest.approx(1.0, rel=0.05)
    assert error[dense].std() == pytest.approx(2.5, rel=0.05)  # 1 + 1.5 x c, c = 1


def test_people_in_crowds_are_under_confident() -> None:
    gt = _sorted(_standing())
    model = replace(EXACT, miss_rate=0.0, hard_fraction=0.0, crowd_miss_rate=0.0, crowd_conf_drop=0.4)
    det = simulate_crowding(gt, 200, model, np.random.default_rng(2))
    sparse, dense = _density_deciles(gt)
    assert det.conf[dense].mean() / det.conf[sparse].mean() == pytest.approx(0.6, abs=0.03)


def test_over_confident_false_positives_show_in_the_confidence_histogram() -> None:
    gt = _sorted(_standing())
    model = replace(EXACT, ghost_ratio=0.5, background_fp_ratio=0.2, overconfident_fraction=0.3)
    det = simulate_crowding(gt, 200, model, np.random.default_rng(3))
    false = ~np.isin(_key(det.frame, det.xy), _key(gt.frame, gt.xy))
    p_high = 0.3 * beta.sf(0.8, 9.0, 1.5) + 0.7 * beta.sf(0.8, 2.0, 3.0)  # about 0.24
    n = int(false.sum())
    assert n > 5000
    assert (det.conf[false] > 0.8).mean() == pytest.approx(p_high, abs=4 * np.sqrt(p_high * (1 - p_high) / n))
    hist = np.histogram(det.conf[false], bins=10, range=(0, 1))[0]
    assert hist[9] > hist[7] < hist[3]  # two modes: the ordinary false positives and the over-confident ones
    classic = DetectionNoise(miss_rate=0.0, hard_fraction=0.0, jitter_px=0.0, static_fp_ratio=0.0,
                             transient_fp_ratio=0.5)
    det = simulate_detections(gt, 200, classic, np.random.default_rng(3))
    false = ~np.isin(_key(det.frame, det.xy), _key(gt.frame, gt.xy))
    hist = np.histogram(det.conf[false], bins=10, range=(0, 1))[0]
    assert hist[9] < hist[7] < hist[3]  # one mode


def test_ghosts_appear_beside_people_in_crowds_only() -> None:
    gt = _sorted(_standing())
    model = replace(EXACT, ghost_ratio=0.3)
    det = simulate_crowding(gt, 200, model, np.random.default_rng(4))
    false = ~np.isin(_key(det.frame, det.xy), _key(gt.frame, gt.xy))
    ghost = det.xy[false]
    in_crowd = ((ghost >= 1000 - 30) & (ghost <= 1120 + 30)).all(axis=1)
    assert in_crowd.mean() > 0.99
    assert false.sum() / 200 == pytest.approx(0.3 * 150, rel=0.05)  # ghost_ratio per person at c = 1


def _filmed(frames: int = 60, n: int = 300) -> MotTable:
    """People standing in a scene filmed by a camera that turns 0.5 degrees and pans (3, -1) px per frame."""
    scene = np.random.default_rng(7).uniform(0, 1500, (n, 2))
    angle = np.deg2rad(0.5)
    rotate = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    rows, r, shift = [], np.eye(2), np.zeros(2)
    for _ in range(frames):
        rows.append(scene @ r.T + shift)
        r, shift = rotate @ r, rotate @ shift + np.array([3.0, -1.0])
    return MotTable.from_points(np.repeat(np.arange(1, frames + 1), n), np.tile(np.arange(1, n + 1), frames),
                                np.concatenate(rows), np.ones(n * frames))


def test_occluders_are_fixed_in_the_scene_and_hide_who_stands_under_them() -> None:
    gt = _filmed()
    model = replace(EXACT, miss_rate=0.0, hard_fraction=0.0, crowd_miss_rate=0.0, occluder_cover=0.3,
                    occluder_radius_px=80.0, occluder_miss_rate=1.0)
    found = _found(gt, simulate_crowding(gt, 60, model, np.random.default_rng(5))).reshape(60, 300)
    # the camera moves, the people stand: each is hidden in every frame or in none
    assert np.all(found.all(axis=0) | ~found.any(axis=0))
    assert 0.1 < 1 - found[0].mean() < 0.4  # about the cover (overlapping discs cover less)
    found = _found(gt, simulate_crowding(gt, 60, replace(model, occluder_miss_rate=0.0), np.random.default_rng(5)))
    assert found.all()


def test_walkers_stay_hidden_for_their_whole_passage_under_an_occluder() -> None:
    rng = np.random.default_rng(8)
    n, frames = 200, 300
    start, heading = rng.uniform(0, 1500, (n, 2)), rng.uniform(0, 2 * np.pi, n)
    velocity = np.column_stack([np.cos(heading), np.sin(heading)])  # 1 px per frame
    f = np.repeat(np.arange(1, frames + 1), n)
    gt = MotTable.from_points(f, np.tile(np.arange(1, n + 1), frames), np.tile(start, (frames, 1))
                              + np.tile(velocity, (frames, 1)) * f[:, None], np.ones(n * frames))
    model = replace(EXACT, miss_rate=0.0, hard_fraction=0.0, crowd_miss_rate=0.0, occluder_cover=0.1,
                    occluder_radius_px=40.0, occluder_miss_rate=1.0)
    hidden = ~_found(gt, simulate_crowding(gt, frames, model, np.random.default_rng(9))).reshape(frames, n)
    runs = [len(r) for col in hidden.T for r in np.split(col, np.flatnonzero(np.diff(col)) + 1) if r[0]]
    assert len(runs) > 20
    assert np.mean(runs) > 20  # chords of 20-60 px discs at 1 px per frame, not flicker


def test_same_seed_same_detections_and_presets_differ() -> None:
    gt = _standing(30)
    a = simulate_crowding(gt, 30, noise_preset("dronecrowd-crowding"), np.random.default_rng(3))
    b = simulate_detections(gt, 30, noise_preset("dronecrowd-crowding"), np.random.default_rng(3))
    np.testing.assert_array_equal(a.box, b.box)
    np.testing.assert_array_equal(a.conf, b.conf)
    c = simulate_crowding(gt, 30, noise_preset("upcount-crowding"), np.random.default_rng(3))
    assert len(c) != len(a)


def test_empty_ground_truth_one_person_and_frames_without_people() -> None:
    model = noise_preset("dronecrowd-crowding")
    assert len(simulate_crowding(MotTable.empty(), 10, model, np.random.default_rng(0))) == 0
    one = MotTable.from_points(np.arange(1, 51), np.ones(50, int), np.full((50, 2), 100.0), np.ones(50))
    det = simulate_crowding(one, 50, model, np.random.default_rng(0))
    assert 0 < len(det) <= 50 + 10 and np.all(det.conf <= 1.0)
    # 20 people standing in frames 1-10 and 21-30 of 40; their rows marked 0 (ignored) in 11-20
    f = np.repeat(np.arange(1, 31), 20)
    xy = np.tile(np.random.default_rng(1).uniform(0, 300, (20, 2)), (30, 1))
    conf = np.where((f > 10) & (f <= 20), 0.0, 1.0)
    gt = MotTable.from_points(f, np.tile(np.arange(1, 21), 30), xy, conf)
    det = simulate_crowding(gt, 40, replace(model, ghost_ratio=1.0, background_fp_ratio=1.0), np.random.default_rng(2))
    assert len(det) > 0
    assert not np.any((det.frame > 10) & (det.frame <= 20)) and det.frame.max() <= 30


@pytest.mark.parametrize(("change", "expectation"), [
    pytest.param({}, does_not_raise(), id="defaults"),
    pytest.param({"crowd_miss_rate": 1.0}, pytest.raises(ConfigError, match="crowd_miss_rate"), id="crowd-miss-1"),
    pytest.param({"occluder_miss_rate": 1.0}, does_not_raise(), id="occluder-hides-all"),
    pytest.param({"occluder_miss_rate": 1.1}, pytest.raises(ConfigError, match="occluder_miss_rate"),
                 id="occluder-miss-above-1"),
    pytest.param({"density_radius_px": 0.0}, pytest.raises(ConfigError, match="density_radius_px"), id="radius-0"),
    pytest.param({"crowd_neighbours": -1.0}, pytest.raises(ConfigError, match="crowd_neighbours"), id="neighbours"),
    pytest.param({"crowd_jitter_px": -0.5}, pytest.raises(ConfigError, match="crowd_jitter_px"), id="jitter"),
    pytest.param({"overconfident_fraction": 1.5}, pytest.raises(ConfigError, match="overconfident_fraction"),
                 id="overconfident"),
    pytest.param({"overconfident_conf": (0.0, 1.0)}, pytest.raises(ConfigError, match="overconfident_conf"),
                 id="beta-0"),
    pytest.param({"miss_burst": 0.5}, pytest.raises(ConfigError, match="miss_burst"), id="burst"),
])
def test_configuration_ranges(change: dict[str, Any], expectation: Any) -> None:
    with expectation:
        CrowdingModel(**change)
