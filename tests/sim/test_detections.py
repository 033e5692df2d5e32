"""The detection-noise model: seeded, and its knobs do what they say."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.sim.detections import DetectionNoise, noise_preset, simulate_detections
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
