"""The gated, component-wise assignment against a dense Hungarian solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from crowdtrack.track import assign
from crowdtrack.track.assign import gated_matching


def _dense(track_xy: np.ndarray, radius: np.ndarray, det_xy: np.ndarray) -> tuple[list[int], list[int]]:
    d = np.linalg.norm(track_xy[:, None, :] - det_xy[None, :, :], axis=2)
    cost = np.minimum(0.0, d - radius[:, None])
    r, c = linear_sum_assignment(cost)
    keep = cost[r, c] < 0
    return r[keep].tolist(), c[keep].tolist()


@pytest.mark.parametrize("seed", range(200))
@pytest.mark.parametrize("dense_pairs", [0, 10**9])  # the column sweep always, the plain distances always
@pytest.mark.parametrize("prune", [0, 10**9])  # pairs beaten by a private pair dropped always, never
def test_component_matching_equals_dense_hungarian(seed: int, dense_pairs: int, prune: int,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(assign, "DENSE_PAIRS", dense_pairs)
    monkeypatch.setattr(assign, "PRUNE_CONTESTED", prune)
    rng = np.random.default_rng(seed)
    n_t, n_d = rng.integers(0, 60, 2)
    side = rng.choice([30.0, 100.0, 400.0])  # from very crowded to sparse
    tracks, dets = rng.uniform(0, side, (n_t, 2)), rng.uniform(0, side, (n_d, 2))
    radius = rng.choice([5.0, 10.0, 20.0], size=n_t)
    t, d = gated_matching(tracks, radius, dets)
    assert (t.tolist(), d.tolist()) == _dense(tracks, radius, dets)


@pytest.mark.parametrize("seed", range(40))
def test_blocks_of_components_equal_dense_hungarian(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Large contested parts are cut into strips along x; tiny blocks make every case take that path."""
    monkeypatch.setattr(assign, "BLOCK_ROWS", int(np.random.default_rng(seed).integers(1, 6)))
    rng = np.random.default_rng(1000 + seed)
    n_t, n_d = rng.integers(20, 150, 2)
    tracks, dets = rng.uniform(0, 120, (n_t, 2)), rng.uniform(0, 120, (n_d, 2))
    radius = rng.choice([5.0, 10.0, 20.0], size=n_t)
    t, d = gated_matching(tracks, radius, dets)
    assert (t.tolist(), d.tolist()) == _dense(tracks, radius, dets)


@pytest.mark.parametrize("seed", range(50))
def test_relative_squared_gains_equal_dense_hungarian(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The crowdtrack preset's gains, ``1 - (d / r)^2``, through best_matching as through a dense solve."""
    rng = np.random.default_rng(2000 + seed)
    n_t, n_d = rng.integers(1, 80, 2)
    tracks, dets = rng.uniform(0, 100, (n_t, 2)), rng.uniform(0, 100, (n_d, 2))
    radius = rng.choice([10.0, 12.5, 15.0], size=n_t)
    t, d, dist = assign.gated_pairs(tracks, radius, dets)
    chosen = assign.best_matching(t, d, 1 - (dist / radius.take(t)) ** 2, tracks[:, 0], dets[:, 0])
    monkeypatch.setattr(assign, "PRUNE_CONTESTED", 0)
    assert chosen.tolist() == assign.best_matching(t, d, 1 - (dist / radius.take(t)) ** 2, tracks[:, 0],
                                                   dets[:, 0]).tolist()
    full = np.linalg.norm(tracks[:, None, :] - dets[None, :, :], axis=2)
    cost = np.minimum(0.0, (full / radius[:, None]) ** 2 - 1)
    r, c = linear_sum_assignment(cost)
    keep = cost[r, c] < 0
    assert (t.take(chosen).tolist(), d.take(chosen).tolist()) == (r[keep].tolist(), c[keep].tolist())


def test_points_spread_over_a_huge_range(monkeypatch: pytest.MonkeyPatch) -> None:
    """More gate columns than int16 holds: the columns widen, the pairs stay exact."""
    monkeypatch.setattr(assign, "DENSE_PAIRS", 0)
    rng = np.random.default_rng(5)
    tracks = np.concatenate([rng.uniform(0, 50, (30, 2)), [[1e7, 0.0], [-3e6, 5.0]]])
    dets = np.concatenate([tracks[:-1] + rng.normal(0, 3, (31, 2)), rng.uniform(0, 50, (10, 2))])
    radius = np.full(len(tracks), 10.0)
    t, d = gated_matching(tracks, radius, dets)
    assert (t.tolist(), d.tolist()) == _dense(tracks, radius, dets)
    assert 30 in t.tolist()


def test_gate_is_strict() -> None:
    t, _ = gated_matching(np.array([[0.0, 0.0]]), np.array([10.0]), np.array([[10.0, 0.0]]))
    assert len(t) == 0
