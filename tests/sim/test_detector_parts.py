"""The pieces the detector models share, against brute force; and the classic model's numbers kept."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdtrack.sim._detector_parts import hidden_states, neighbour_counts, same_frame_pairs
from crowdtrack.sim.detections import noise_preset, simulate_detections
from crowdtrack.types import MotTable


def _brute_pairs(frame: np.ndarray, xy: np.ndarray, radius: float) -> set[tuple[int, int]]:
    return {(i, j) for i in range(len(frame)) for j in range(i + 1, len(frame))
            if frame[i] == frame[j] and np.hypot(*(xy[i] - xy[j])) <= radius}


@given(st.integers(0, 40), st.integers(1, 4), st.floats(0.5, 30.0), st.integers(0, 10_000))
def test_same_frame_pairs_and_counts_agree_with_brute_force(n: int, frames: int, radius: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    frame = np.sort(rng.integers(1, frames + 1, n))
    xy = rng.uniform(0, 60, (n, 2))
    pairs = same_frame_pairs(frame, xy, radius)
    assert {tuple(p) for p in pairs.tolist()} == _brute_pairs(frame, xy, radius)
    expected = np.zeros(n, np.int64)
    for i, j in _brute_pairs(frame, xy, radius):
        expected[[i, j]] += 1
    np.testing.assert_array_equal(neighbour_counts(frame, xy, radius), expected)


def test_hidden_states_follow_each_rows_rate() -> None:
    # 400 people over 400 frames: hidden at rate 0.8 in frames 1-200, then 0.1 in 201-400 (mean burst 5)
    n, frames = 400, 400
    frame = np.repeat(np.arange(1, frames + 1), n)
    person = np.tile(np.arange(n), frames)
    row_miss = np.where(frame <= 200, 0.8, 0.1)
    hidden = hidden_states(person, frame, np.full(n, 0.8), 5.0, np.random.default_rng(0), row_miss=row_miss)
    settle = 40  # frames the chain takes to forget the rate before (it keeps (1 - p_out - p_in)^k = 0.78^k of it)
    assert hidden[frame <= 200].mean() == pytest.approx(0.8, abs=0.01)
    assert hidden[frame > 200 + settle].mean() == pytest.approx(0.1, abs=0.01)


def _crowd() -> MotTable:
    rng = np.random.default_rng(11)
    start, velocity = rng.uniform(0, 600, (60, 2)), rng.normal(0, 1.0, (60, 2))
    f, ids = np.repeat(np.arange(1, 41), 60), np.tile(np.arange(1, 61), 40)
    xy = start[ids - 1] + velocity[ids - 1] * f[:, None] + np.array([2.0, -1.0]) * f[:, None]
    return MotTable.from_points(f, ids, xy, np.ones(len(f)))


@pytest.mark.parametrize(("preset", "rows", "frame_sum", "xy_sum", "conf_sum"), [
    # measured with the model before the other detector models were added (main at 6f0cf2b)
    pytest.param("dronecrowd", 2377, 48439, 1348729.616484, 1458.191520, id="dronecrowd"),
    pytest.param("upcount", 2509, 50751, 1434066.270711, 1602.227728, id="upcount"),
    pytest.param("dronecrowd-image-fp", 2318, 47315, 1284041.232981, 1439.547831, id="dronecrowd-image-fp"),
    pytest.param("upcount-image-fp", 2197, 44641, 1239698.792971, 1476.848951, id="upcount-image-fp"),
])
def test_the_classic_presets_give_the_detections_they_gave_before(preset: str, rows: int, frame_sum: int,
                                                                   xy_sum: float, conf_sum: float) -> None:
    det = simulate_detections(_crowd(), 40, noise_preset(preset), np.random.default_rng(4))
    assert (len(det), int(det.frame.sum())) == (rows, frame_sum)
    assert det.xy.sum() == pytest.approx(xy_sum, abs=1e-4)
    assert det.conf.sum() == pytest.approx(conf_sum, abs=1e-4)
