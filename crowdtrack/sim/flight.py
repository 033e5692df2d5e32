"""The simulated drone's flight: a pose per frame, and the telemetry a real drone would log.

A flight is a start pose and a list of segments, each with a duration, a ground velocity, a yaw
rate and a climb rate; after the last segment the drone hovers. Small vibration (smooth random
angles and offsets, the gimbal's residual shake) is added on top. The telemetry is the pose the
image was rendered with (latitude / longitude from the local ENU position around a geodetic
origin, through pymap3d on WGS84), so that geo-referencing can be tested exactly; noise on it is
a separate knob of the geo tests.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymap3d

from crowdtrack.errors import ConfigError, require
from crowdtrack.geo.camera import PosePath

#: Header of ``telemetry.csv``.
TELEMETRY_COLUMNS = ("frame", "time_s", "lat", "lon", "alt_m", "heading_deg", "gimbal_pitch_deg")


@dataclass(frozen=True, slots=True)
class FlightSegment:
    """A stretch of the flight with constant rates.

    Attributes:
        duration_s: how long it lasts.
        velocity_mps: (east, north) ground velocity.
        yaw_rate_dps: heading change, degrees per second (clockwise).
        climb_mps: altitude change per second.
    """

    duration_s: float
    velocity_mps: tuple[float, float] = (0.0, 0.0)
    yaw_rate_dps: float = 0.0
    climb_mps: float = 0.0

    def __post_init__(self) -> None:
        require(self, ("duration_s",), lambda v: v > 0, "> 0")


@dataclass(frozen=True, slots=True)
class FlightConfig:
    """Start pose, segments, vibration and the geodetic origin.

    Attributes:
        altitude_m: starting height above the ground.
        heading_deg: starting heading (clockwise from north).
        gimbal_pitch_deg: -90 is nadir.
        segments: the flight plan; hover after the last one.
        vibration_deg: std of the smooth angular shake.
        vibration_m: std of the smooth positional shake.
        origin_lat, origin_lon: WGS84 of the local ENU origin (the ground under the start).
        min_altitude_m, max_altitude_m: the flight must stay within these.
    """

    altitude_m: float = 100.0
    heading_deg: float = 0.0
    gimbal_pitch_deg: float = -90.0
    segments: tuple[FlightSegment, ...] = ()
    vibration_deg: float = 0.05
    vibration_m: float = 0.02
    origin_lat: float = 52.4064
    origin_lon: float = 16.9252
    min_altitude_m: float = 5.0
    max_altitude_m: float = 500.0

    def __post_init__(self) -> None:
        require(self, ("altitude_m", "min_altitude_m", "max_altitude_m"), lambda v: 0 < v <= 10_000,
                "in (0, 10,000] m")
        require(self, ("heading_deg",), lambda v: True, "a finite number")
        require(self, ("vibration_deg", "vibration_m"), lambda v: 0 <= v <= 10, "in [0, 10]")
        require(self, ("gimbal_pitch_deg",), lambda v: -90.0 <= v < 0.0, "in [-90, 0)")
        require(self, ("origin_lat",), lambda v: -90.0 < v < 90.0, "in (-90, 90)")
        require(self, ("origin_lon",), lambda v: -180.0 <= v <= 180.0, "in [-180, 180]")


#: A simulated flight is the camera's path over the clip's frames (0-based: ``flight.at(0)`` is frame 1).
Flight = PosePath


def fly(config: FlightConfig, frames: int, fps: float, rng: np.random.Generator) -> Flight:
    """Integrate the flight plan over ``frames`` frames at ``fps`` and add the vibration.

    Raises:
        ConfigError: when the plan leaves the allowed altitude range.
    """
    t = np.arange(frames) / fps
    rates = np.zeros((frames, 4))  # ve, vn, yaw rate, climb rate in force during each frame
    start = 0.0
    for seg in config.segments:  # a loop over the few segments, not over frames
        during = (t >= start) & (t < start + seg.duration_s)
        rates[during] = (*seg.velocity_mps, seg.yaw_rate_dps, seg.climb_mps)
        start += seg.duration_s
    travelled = np.concatenate([np.zeros((1, 4)), np.cumsum(rates[:-1], axis=0) / fps])
    alt = config.altitude_m + travelled[:, 3]
    if alt.min() < config.min_altitude_m or alt.max() > config.max_altitude_m:
        raise ConfigError("flight", f"the altitude goes from {alt.min():.4g} to {alt.max():.4g} m, outside "
                                    f"[{config.min_altitude_m:g}, {config.max_altitude_m:g}] m")
    shake = [_smooth_noise(frames, fps, rng) for _ in range(4)]  # no roll: the gimbal holds it, and the
    # telemetry has no roll column, so the logged pose stays the exact one
    return Flight(east_m=travelled[:, 0] + config.vibration_m * shake[0],
                  north_m=travelled[:, 1] + config.vibration_m * shake[1],
                  alt_m=alt,
                  heading_deg=(config.heading_deg + travelled[:, 2] + config.vibration_deg * shake[2]) % 360.0,
                  pitch_deg=config.gimbal_pitch_deg + config.vibration_deg * shake[3],  # may pass nadir a little
                  roll_deg=np.zeros(frames), fps=fps)


def _smooth_noise(frames: int, fps: float, rng: np.random.Generator, period_s: float = 0.5) -> np.ndarray:
    """Unit-std random signal without frame-to-frame jumps: white noise smoothed over ``period_s``."""
    width = max(1, int(period_s * fps))
    raw = rng.normal(0, 1, frames + 2 * width)
    kernel = np.hanning(2 * width + 1)
    smooth = np.convolve(raw, kernel / kernel.sum(), mode="same")[width:width + frames]
    std = smooth.std()
    return smooth / std if std > 0 else smooth


def telemetry_rows(flight: Flight, config: FlightConfig) -> list[tuple[int | float, ...]]:
    """One row per frame in ``TELEMETRY_COLUMNS`` order (frames 1-based)."""
    lat, lon, _ = pymap3d.enu2geodetic(flight.east_m, flight.north_m, np.zeros(len(flight)), config.origin_lat,
                                       config.origin_lon, 0.0)
    times = np.arange(len(flight)) / flight.fps
    return [(i + 1, round(float(times[i]), 6), float(lat[i]), float(lon[i]), float(flight.alt_m[i]),
             float(flight.heading_deg[i]), float(flight.pitch_deg[i])) for i in range(len(flight))]


def write_telemetry(path: Path, flight: Flight, config: FlightConfig) -> None:
    """``telemetry.csv``: full-precision values (``repr`` of floats), so nothing is lost to rounding."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(TELEMETRY_COLUMNS)
        writer.writerows(telemetry_rows(flight, config))
