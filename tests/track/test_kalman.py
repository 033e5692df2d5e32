"""The batched filter against a plain per-track filter written from the textbook equations."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.track import kalman
from crowdtrack.track.kalman import KalmanParams


class _OneTrack:
    """A per-object filter, written the straightforward way (filterpy's procedure form)."""

    def __init__(self, xy: np.ndarray, p: KalmanParams) -> None:
        self.x = np.array([xy[0], xy[1], 0.0, 0.0])
        self.P = np.diag([p.measurement_std**2] * 2 + [p.initial_velocity_std**2] * 2)
        self.Q, self.R = p.process_noise, np.eye(2) * p.measurement_std**2
        self.H = np.hstack([np.eye(2), np.zeros((2, 2))])

    def predict(self) -> None:
        self.x = kalman.F @ self.x
        self.P = kalman.F @ self.P @ kalman.F.T + self.Q

    def update(self, z: np.ndarray) -> None:
        s = self.H @ self.P @ self.H.T + self.R
        gain = self.P @ self.H.T @ np.linalg.inv(s)
        self.x = self.x + gain @ (z - self.H @ self.x)
        self.P = (np.eye(4) - gain @ self.H) @ self.P


def test_batched_filter_equals_per_track_filter_over_1000_steps() -> None:
    rng = np.random.default_rng(0)
    p = KalmanParams(measurement_std=1.5, accel_std=0.4, initial_velocity_std=2.0)
    n = 12
    start = rng.uniform(0, 500, (n, 2))
    velocity = rng.normal(0, 1.0, (n, 2))
    singles = [_OneTrack(xy, p) for xy in start]
    mean, cov = kalman.initiate(start, p)
    for step in range(1, 1001):
        mean, cov = kalman.predict(mean, cov, p)
        for s in singles:
            s.predict()
        seen = np.flatnonzero(rng.random(n) < 0.7)  # some tracks miss their detection
        z = start[seen] + velocity[seen] * step + rng.normal(0, 1.5, (len(seen), 2))
        m, c = kalman.update(mean[seen], cov[seen], z, p)
        mean[seen], cov[seen] = m, c
        for i, zi in zip(seen, z, strict=True):
            singles[i].update(zi)
    np.testing.assert_allclose(mean, [s.x for s in singles], rtol=0, atol=1e-9)
    np.testing.assert_allclose(kalman.full_covariance(cov), [s.P for s in singles], rtol=0, atol=1e-9)


def test_predict_map_is_predict_as_one_product() -> None:
    """The tracker predicts its rows with ``predict_map``; it must be ``predict`` (to rounding)."""
    rng = np.random.default_rng(2)
    p = KalmanParams(accel_std=0.7)
    mean, cov = rng.normal(0, 50, (20, 4)), rng.uniform(0, 9, (20, 3))
    linear, offset = kalman.predict_map(p)
    row = np.hstack([mean, cov]) @ linear + offset
    want_mean, want_cov = kalman.predict(mean, cov, p)
    np.testing.assert_allclose(row[:, :4], want_mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(row[:, 4:], want_cov, rtol=0, atol=1e-12)


def test_warp_moves_position_fully_and_velocity_linearly() -> None:
    rng = np.random.default_rng(1)
    theta, scale = 0.3, 1.1
    a = scale * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    affine = np.hstack([a, [[5.0], [-3.0]]])
    mean = rng.normal(0, 10, (5, 4))
    _, cov = kalman.initiate(mean[:, :2], KalmanParams())
    cov = kalman.predict(mean, cov, KalmanParams())[1]
    m, c = kalman.warp(mean, cov, affine)
    np.testing.assert_allclose(m[:, :2], mean[:, :2] @ a.T + affine[:, 2], atol=1e-12)
    np.testing.assert_allclose(m[:, 2:], mean[:, 2:] @ a.T, atol=1e-12)
    big = np.kron(np.eye(2), a)  # state order (px, py, vx, vy): diag(A, A)
    full = kalman.full_covariance(cov)
    np.testing.assert_allclose(kalman.full_covariance(c), big @ full @ big.T, atol=1e-12)


def test_warp_refuses_a_shear() -> None:
    with pytest.raises(ValueError, match="similarity"):
        kalman.warp(np.zeros((1, 4)), np.ones((1, 3)), np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0]]))
