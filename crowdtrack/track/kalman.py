"""Constant-velocity Kalman filter on image points, batched over tracks.

State ``x = (px, py, vx, vy)`` in px and px/frame, one row per track. The noise is isotropic
and the two image axes never mix (camera-motion warps are similarities: rotation, uniform scale,
translation), so the 4 x 4 covariance of every track is ``kron(C, I2)`` for a 2 x 2 matrix
``C = [[pp, pv], [pv, vv]]`` of one axis: it is stored as those three numbers, (T, 3). A frame
then costs a dozen operations on (T,) arrays whatever the number of tracks (no per-track
objects, unlike filterpy-based trackers whose per-track ``predict`` dominates their run time).
``full_covariance`` gives back the 4 x 4 matrices.

Noise model (``KalmanParams``): the measurement is the detected point with isotropic noise
``measurement_std``; the motion is a random walk on velocity (discrete white-noise acceleration,
``accel_std`` px/frame^2), the usual choice for pedestrians seen from above at 25-30 fps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import require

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
        require(self, ("measurement_std", "accel_std", "initial_velocity_std"), lambda v: v > 0, "> 0")

    @property
    def process_noise(self) -> np.ndarray:
        """Q = G G^T accel_std^2 with G = (1/2, 1/2, 1, 1) per axis (white-noise acceleration), 4 x 4."""
        q = self.accel_std**2
        return q * np.array([[0.25, 0.0, 0.5, 0.0], [0.0, 0.25, 0.0, 0.5], [0.5, 0.0, 1.0, 0.0], [0.0, 0.5, 0.0, 1.0]])


def full_covariance(cov: np.ndarray) -> np.ndarray:
    """(T, 4, 4) covariances from the (T, 3) per-axis form ``(pp, pv, vv)``."""
    out = np.zeros((len(cov), 4, 4))
    for axis in (0, 1):
        p, v = axis, axis + 2
        out[:, p, p], out[:, p, v], out[:, v, p], out[:, v, v] = cov[:, 0], cov[:, 1], cov[:, 1], cov[:, 2]
    return out


def initiate(xy: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """States of new tracks at the points ``xy`` (N, 2), at rest.

    >>> m, c = initiate(np.array([[3.0, 4.0]]), KalmanParams())
    >>> m.tolist(), c.tolist()
    ([[3.0, 4.0, 0.0, 0.0]], [[4.0, 0.0, 9.0]])
    """
    n = len(xy)
    mean = np.zeros((n, 4))
    mean[:, :2] = xy
    cov = np.empty((n, 3))
    cov[:] = (params.measurement_std**2, 0.0, params.initial_velocity_std**2)
    return mean, cov


def predict(mean: np.ndarray, cov: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """One frame ahead: ``x = F x``, ``P = F P F^T + Q``.

    Per axis, with ``F = [[1, 1], [0, 1]]`` and ``Q = q [[1/4, 1/2], [1/2, 1]]``:
    ``pp' = pp + 2 pv + vv + q/4``, ``pv' = pv + vv + q/2``, ``vv' = vv + q``.

    >>> m, c = predict(np.array([[0.0, 0.0, 1.0, 2.0]]), np.zeros((1, 3)), KalmanParams(accel_std=1.0))
    >>> m.tolist(), c.tolist()
    ([[1.0, 2.0, 1.0, 2.0]], [[0.25, 0.5, 1.0]])
    """
    q = params.accel_std**2
    return mean @ F.T, cov @ _COV_STEP.T + q * _COV_NOISE  # two small matrix products: fewer numpy calls


#: The per-axis covariance recursion of ``predict`` as a linear map of ``(pp, pv, vv)``, plus noise.
_COV_STEP = np.array([[1.0, 2.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
_COV_NOISE = np.array([0.25, 0.5, 1.0])


def predict_map(params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """``predict`` as one affine map of the row ``(mean, cov)``: ``row @ M + c`` with M (7, 7), c (7,).

    So that a tracker keeping its states in one row per track predicts them all with a single
    matrix product (``tests/track/test_kalman.py`` checks it against ``predict``).
    """
    m = np.zeros((7, 7))
    m[:4, :4], m[4:, 4:] = F.T, _COV_STEP.T
    c = np.zeros(7)
    c[4:] = params.accel_std**2 * _COV_NOISE
    return m, c


def update(mean: np.ndarray, cov: np.ndarray, z: np.ndarray, params: KalmanParams) -> tuple[np.ndarray, np.ndarray]:
    """Correct the states with measured points ``z`` (T, 2), one per row.

    ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x = x + K (z - H x)``, ``P = (I - K H) P`` with
    ``H = [I 0]``; per axis S is the scalar ``pp + r`` and ``K = (pp, pv) / S``.

    >>> m, c = initiate(np.array([[0.0, 0.0]]), KalmanParams())
    >>> m, c = update(m, c, np.array([[2.0, 0.0]]), KalmanParams())
    >>> m[0, :2].tolist()
    [1.0, 0.0]
    """
    pp, pv, vv = cov[:, 0], cov[:, 1], cov[:, 2]
    s = pp + params.measurement_std**2
    k_p, k_v = pp / s, pv / s  # gain on position and on velocity, the same on both axes
    innovation = z - mean[:, :2]
    out_mean = mean.copy()
    out_mean[:, :2] += k_p[:, None] * innovation
    out_mean[:, 2:] += k_v[:, None] * innovation
    out = np.empty_like(cov)
    out[:, 0] = pp - k_p * pp
    out[:, 1] = pv - k_p * pv
    out[:, 2] = vv - k_v * pv
    return out_mean, out


def warp(mean: np.ndarray, cov: np.ndarray, affine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move states into the next frame's image by a 2 x 3 similarity camera-motion warp.

    The position takes the whole map ``p' = A p + t``; the velocity, a difference of positions,
    takes only its linear part ``v' = A v``; with ``A = s R`` every covariance term scales by s^2.

    Raises:
        ValueError: when A is not a rotation times a uniform scale.

    >>> a = np.array([[0.0, -1.0, 10.0], [1.0, 0.0, 0.0]])  # a quarter turn, then 10 px right
    >>> m, _ = warp(np.array([[1.0, 0.0, 1.0, 0.0]]), np.ones((1, 3)), a)
    >>> m.tolist()
    [[10.0, 1.0, 0.0, 1.0]]
    """
    a, t = affine[:, :2], affine[:, 2]
    if not (np.isclose(a[0, 0], a[1, 1], rtol=0, atol=1e-9) and np.isclose(a[0, 1], -a[1, 0], rtol=0, atol=1e-9)):
        raise ValueError(f"camera-motion warp must be a similarity (rotation, uniform scale, shift), got {a.tolist()}")
    scale2 = a[0, 0] ** 2 + a[1, 0] ** 2
    out = np.empty_like(mean)
    out[:, :2] = mean[:, :2] @ a.T + t
    out[:, 2:] = mean[:, 2:] @ a.T
    return out, cov * scale2
