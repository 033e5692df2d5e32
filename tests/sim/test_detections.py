"""The detection-noise model: seeded, and its knobs do what they say."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.sim.detections import DetectionNoise, noise_preset, scene_motion, simulate_detections
from crowdtrack.types import MotTable


def _crowd(n: int = 200, frames: int = 400) -> MotTable:
    xy = np.random.default_rng(5).uniform(0, 1000, (n, 2))
    return MotTable.from_points(np.repeat(np.arange(1, frames + 1), n), np.tile(np.arange(1, n + 1), frames),
                                np.tile(xy, (frames, 1)), np.ones(n * frames))


def test_same_seed_same_detections() -> None:
    gt = _crowd(50, 50)
    a = simulate_detections(gt, 50, noise_preset("dronecrowd"), np.random.default_rng(3))
    b = simulate_detections(gt, 50, noise_preset("dronecrowd"), np.random.default_rng(3))
    np.testing.assert_array_equal(a.box, b.box)
    np.testing.assert_array_equal(a.conf, b.conf)


def test_miss_rate_and_burst_length_are_as_configured() -> None:
    noise = DetectionNoise(miss_rate=0.3, hard_fraction=0.0, miss_burst=10.0, jitter_px=0.0, static_fp_ratio=0.0,
                           transient_fp_ratio=0.0)
    gt = _crowd()
    det = simulate_detections(gt, 400, noise, np.random.default_rng(0))
    assert len(det) / len(gt) == pytest.approx(0.7, abs=0.02)
    # Runs of misses of one person: mean length about miss_burst.
    seen = np.zeros((400, 200), dtype=bool)
    person = {tuple(p): i for i, p in enumerate(np.round(gt.xy[:200], 6))}
    for f, p in zip(det.frame, np.round(det.xy, 6), strict=True):
        seen[f - 1, person[tuple(p)]] = True
    runs = [len(r) for col in (~seen).T for r in np.split(col, np.flatnonzero(np.diff(col)) + 1) if r[0]]
    assert np.mean(runs) == pytest.approx(10.0, rel=0.15)


def test_false_positives_have_lower_confidence() -> None:
    noise = DetectionNoise(miss_rate=0.0, hard_fraction=0.0, jitter_px=0.0)
    gt = _crowd(100, 100)
    det = simulate_detections(gt, 100, noise, np.random.default_rng(1))
    true = np.isin(np.round(det.xy, 6).view([("x", float), ("y", float)]).ravel(),
                   np.round(gt.xy[:100], 6).view([("x", float), ("y", float)]).ravel())
    assert det.conf[true].mean() > det.conf[~true].mean() + 0.2
    assert (~true).sum() > 0.2 * 100 * 100 * (noise.static_fp_ratio * noise.static_fp_rate)


def test_bad_knobs_are_refused() -> None:
    with pytest.raises(ConfigError, match="miss_rate"):
        DetectionNoise(miss_rate=1.0)
    with pytest.raises(ConfigError, match="preset"):
        noise_preset("thermal")


def _filmed(frames: int = 60, n: int = 80) -> tuple[MotTable, list[np.ndarray]]:
    """People standing still in the scene, filmed by a camera that turns 0.5 degrees, zooms by 0.2 %
    and pans (3, -1) px per frame: their image positions, and the frame-1-to-frame-f similarities."""
    scene = np.random.default_rng(7).uniform(200, 800, (n, 2))
    angle, zoom = np.deg2rad(0.5), 1.002
    step = np.array([[zoom * np.cos(angle), -zoom * np.sin(angle), 3.0],
                     [zoom * np.sin(angle), zoom * np.cos(angle), -1.0], [0.0, 0.0, 1.0]])
    maps, rows = [np.eye(3)], []
    for f in range(1, frames + 1):
        if f > 1:
            maps.append(step @ maps[-1])
        rows.append(scene @ maps[-1][:2, :2].T + maps[-1][:2, 2])
    gt = MotTable.from_points(np.repeat(np.arange(1, frames + 1), n), np.tile(np.arange(1, n + 1), frames),
                              np.concatenate(rows), np.ones(n * frames))
    return gt, maps


def test_scene_motion_recovers_the_cameras_motion_from_the_people() -> None:
    gt, truth = _filmed()
    maps = scene_motion(gt, 60)
    for f in (1, 2, 30, 60):
        np.testing.assert_allclose(maps[f], truth[f - 1], atol=1e-6)


def test_persistent_false_positives_stay_at_their_place_in_the_scene() -> None:
    gt, truth = _filmed()
    noise = DetectionNoise(miss_rate=0.0, hard_fraction=0.0, jitter_px=0.0, static_fp_ratio=0.1, static_fp_rate=0.9,
                           transient_fp_ratio=0.0)
    det = simulate_detections(gt, 60, noise, np.random.default_rng(2))
    inverse = np.linalg.inv(np.stack(truth))[det.frame - 1]
    back = (inverse[:, :2, :2] @ det.xy[:, :, None])[:, :, 0] + inverse[:, :2, 2]  # where frame 1 saw each point
    places = np.unique(np.round(back, 3), axis=0)
    assert len(places) == 80 + 8  # the 80 people and the 8 false spots, each always at one place
    det = simulate_detections(gt, 60, replace(noise, static_fp_follow_scene=False), np.random.default_rng(2))
    people = np.isin(np.round(det.xy, 6).view([("x", float), ("y", float)]).ravel(),
                     np.round(gt.xy, 6).view([("x", float), ("y", float)]).ravel())
    assert len(np.unique(np.round(det.xy[~people], 3), axis=0)) <= 8  # the old model: fixed in the image
