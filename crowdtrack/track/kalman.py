"""Constant-velocity Kalman filter on image points, batched over tracks.

State ``x = (px, py, vx, vy)`` in px and px/frame, one row per track; covariances are (T, 4, 4).
The functions are pure: they take the arrays of all tracks and return new ones, so a frame costs
a handful of array operations whatever the number of tracks (no per-track objects, unlike
filterpy-based trackers whose per-track ``predict`` dominates their run time).

Noise model (``KalmanParams``): the measurement is the detected point with isotropic noise
``measurement_std``; the motion is a random walk on velocity (discrete white-noise acceleration,
``accel_std`` px/frame^2), the usual choice for pedestrians seen from above at 25-30 fps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import ConfigError

#: x_{t+1} = F x_t (dt = 1 frame).
F = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


@dataclass(frozen=True, slots=True)
class KalmanParams:
    """Noise levels of the point filter.

    Attributes:
        measurement_std: detection noise, px.
        accel_std: process noise as an acceleration, px/frame^2.
        initial_velocity_std: spread of the unknown velocity of a new track, px/frame.
    """

    measurement_std: float = 2.0
    accel_std: float = 0.3
    initial_velocity_std: float = 3.0

    def __post_init__(self) -> None:
        for name in ("measurement_std", "accel_std", "initial_velocity_std"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name)}")

    @property
    def process_noise(self) -> np.ndarray:
        """Q = G G^T accel_std^2 with G = (1/2, 1/2, 1, 1) per axis (white-noise acceleration)."""
        q = self.accel_std**2
        return q * np.array([[0.25, 0.0, 0.5, 0.0], [0.0, 0.25, 0.0, 0.5], [0.5, 0.0, 1.0, 0.0], [0.0, 0.5, 0.0, 1.0]])


def initiate(xy: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """States of new tracks at the points ``xy`` (N, 2), at rest.

    >>> m, P = initiate(np.array([[3.0, 4.0]]), KalmanParams())
    >>> m.tolist(), P[0].diagonal().tolist()
    ([[3.0, 4.0, 0.0, 0.0]], [4.0, 4.0, 9.0, 9.0])
    """
    n = len(xy)
    mean = np.zeros((n, 4))
    mean[:, :2] = xy
    var = np.array([params.measurement_std**2] * 2 + [params.initial_velocity_std**2] * 2)
    cov = np.broadcast_to(np.diag(var), (n, 4, 4)).copy()
    return mean, cov


def predict(mean: np.ndarray, cov: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """One frame ahead: ``x = F x``, ``P = F P F^T + Q``.

    >>> m, P = predict(np.array([[0.0, 0.0, 1.0, 2.0]]), np.zeros((1, 4, 4)), KalmanParams())
    >>> m.tolist()
    [[1.0, 2.0, 1.0, 2.0]]
    """
    # F = [[I, I], [0, I]] in 2 x 2 blocks, so with P = [[A, B], [C, D]]:
    # F P F^T = [[A + B + C + D, B + D], [C + D, D]]; written out, it costs less than two products.
    p, v = mean[:, :2], mean[:, 2:]
    mean = np.concatenate([p + v, v], axis=1)
    a, b, c, dd = cov[:, :2, :2], cov[:, :2, 2:], cov[:, 2:, :2], cov[:, 2:, 2:]
    out = np.empty_like(cov)
    out[:, 2:, 2:] = dd
    out[:, :2, 2:] = b + dd
    out[:, 2:, :2] = c + dd
    out[:, :2, :2] = a + b + out[:, 2:, :2]
    out += params.process_noise
    return mean, out


def update(mean: np.ndarray, cov: np.ndarray, z: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """Correct the states with measured points ``z`` (T, 2), one per row.

    ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x = x + K (z - H x)``, ``P = (I - K H) P`` with
    ``H = [I 0]``; S is 2 x 2 and inverted in closed form.

    >>> m, P = initiate(np.array([[0.0, 0.0]]), KalmanParams())
    >>> m, P = update(m, P, np.array([[2.0, 0.0]]), KalmanParams())
    >>> m[0, :2].tolist()
    [1.0, 0.0]
    """
    r = params.measurement_std**2
    s00, s01 = cov[:, 0, 0] + r, cov[:, 0, 1]
    s10, s11 = cov[:, 1, 0], cov[:, 1, 1] + r
    det = s00 * s11 - s01 * s10
    s_inv = np.empty((len(mean), 2, 2))
    s_inv[:, 0, 0], s_inv[:, 0, 1] = s11 / det, -s01 / det
    s_inv[:, 1, 0], s_inv[:, 1, 1] = -s10 / det, s00 / det
    gain = cov[:, :, :2] @ s_inv  # (T, 4, 2)
    innovation = z - mean[:, :2]
    mean = mean + np.einsum("tij,tj->ti", gain, innovation)
    cov = cov - gain @ cov[:, :2, :]  # (I - K H) P, with H P = the first two rows of P
    return mean, cov


def warp(mean: np.ndarray, cov: np.ndarray, affine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move states into the next frame's image by a 2 x 3 affine camera-motion warp.

    The position takes the whole affine map ``p' = A p + t``; the velocity, a difference of
    positions, takes only its linear part ``v' = A v``; covariances follow by ``M P M^T`` with
    ``M = diag(A, A)``.

    >>> a = np.array([[0.0, -1.0, 10.0], [1.0, 0.0, 0.0]])  # a quarter turn, then 10 px right
    >>> m, _ = warp(np.array([[1.0, 0.0, 1.0, 0.0]]), np.zeros((1, 4, 4)), a)
    >>> m.tolist()
    [[10.0, 1.0, 0.0, 1.0]]
    """
    a, t = affine[:, :2], affine[:, 2]
    m = np.zeros((4, 4))
    m[:2, :2] = a
    m[2:, 2:] = a
    mean = mean @ m.T
    mean[:, :2] += t
    return mean, m @ cov @ m.T
