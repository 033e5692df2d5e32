"""Tracks from image pixels onto the ground: every frame's camera pose from telemetry, every point's ray.

The camera model and its conventions are :mod:`crowdtrack.geo.camera`'s (local ENU metres, OpenCV
camera axes, pixel ``i`` covering ``[i, i + 1)``). This module batches them over frames: a
video's poses become arrays (:class:`FramePoses`), and all of a run's tracked points go through
one vectorised ray-plane intersection (:func:`georeference`), so 2,000 tracks over 10,000 frames
take seconds. The local ENU origin is the telemetry's first fix unless the caller names one
(``crowdtrack sim`` records its own in ``camera.json``), and WGS84 goes through ``pymap3d``.

Annotations and tracks mark heads, so points are intersected with the plane at head height
(``HEAD_HEIGHT_M`` above the ground) by default: at 60 m and 40 m from nadir, the ground plane
instead would put a person 1.2 m too far out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np
import pymap3d

from crowdtrack.errors import InputError
from crowdtrack.geo.camera import HEAD_HEIGHT_M, Intrinsics, Pose, PosePath, ground_reach, image_border

#: Mean Earth radius, m (plausibility distances need no better).
EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True, slots=True)
class FramePoses:
    """The camera at every frame 1..F: its intrinsics, the map's origin, and its path in local ENU.

    Attributes:
        intr: the camera's intrinsics (one camera for the whole video).
        origin_lat, origin_lon: WGS84 of the local ENU origin (on the ground, height 0).
        path: the camera's pose at every frame (``east_m``, ``north_m``, ``alt_m``, the angles,
            ``fps``; also readable here directly: ``poses.alt_m`` is ``poses.path.alt_m``).
    """

    intr: Intrinsics
    origin_lat: float
    origin_lon: float
    path: PosePath

    def __post_init__(self) -> None:
        if not np.all(np.isfinite(self.path.alt_m)) or np.any(self.path.alt_m <= 0):
            raise InputError("poses", "camera heights must be finite and above the ground")

    @classmethod
    def from_arrays(cls, intr: Intrinsics, origin_lat: float, origin_lon: float, east_m: np.ndarray,
                    north_m: np.ndarray, alt_m: np.ndarray, heading_deg: np.ndarray, pitch_deg: np.ndarray,
                    roll_deg: np.ndarray, fps: float) -> FramePoses:
        """Poses from the (F,) arrays of the :class:`Pose` fields.

        Raises:
            InputError: arrays of different lengths, or a camera not above the ground.
        """
        try:
            path = PosePath(east_m, north_m, alt_m, heading_deg, pitch_deg, roll_deg, fps)
        except ValueError as err:
            raise InputError("poses", str(err)) from None
        return cls(intr, origin_lat, origin_lon, path)

    east_m = property(lambda self: self.path.east_m, doc="(F,) camera east, m.")
    north_m = property(lambda self: self.path.north_m, doc="(F,) camera north, m.")
    alt_m = property(lambda self: self.path.alt_m, doc="(F,) camera height above the ground plane, m.")
    heading_deg = property(lambda self: self.path.heading_deg, doc="(F,) heading, degrees clockwise from north.")
    pitch_deg = property(lambda self: self.path.pitch_deg, doc="(F,) gimbal pitch, degrees (-90 nadir).")
    roll_deg = property(lambda self: self.path.roll_deg, doc="(F,) roll about the optical axis, degrees.")
    fps = property(lambda self: self.path.fps, doc="Frames per second of the video.")

    def __len__(self) -> int:
        return len(self.path)

    def pose(self, frame: int) -> Pose:
        """The pose of 1-based ``frame``, for :mod:`crowdtrack.geo.camera`'s one-pose functions."""
        return self.path.at(frame - 1)

    def rotations(self) -> np.ndarray:
        """(F, 3, 3) camera-to-ENU rotations, the batched form of :meth:`Pose.rotation`."""
        return rotations(self.heading_deg, self.pitch_deg, self.roll_deg)

    def lat_lon(self) -> tuple[np.ndarray, np.ndarray]:
        """(F,) WGS84 latitude and longitude of the camera."""
        ll = lon_lat(np.column_stack([self.east_m, self.north_m]), self.origin_lat, self.origin_lon)
        return ll[:, 1], ll[:, 0]


def rotations(heading_deg: np.ndarray, pitch_deg: np.ndarray, roll_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3) ``R = R_up(-psi) R0 R_x(theta) R_z(phi)`` for arrays of angles (see ``geo.camera``).

    >>> r = rotations(np.array([30.0]), np.array([-45.0]), np.array([5.0]))[0]
    >>> bool(np.allclose(r, Pose(heading_deg=30.0, pitch_deg=-45.0, roll_deg=5.0).rotation()))
    True
    """
    psi, theta, phi = (np.radians(np.asarray(a, dtype=float)) for a in (heading_deg, pitch_deg, roll_deg))
    n = len(psi)
    r_up = np.zeros((n, 3, 3))
    r_up[:, 0, 0], r_up[:, 0, 1], r_up[:, 1, 0], r_up[:, 1, 1] = np.cos(psi), np.sin(psi), -np.sin(psi), np.cos(psi)
    r_up[:, 2, 2] = 1.0
    r0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    r_x = np.zeros((n, 3, 3))
    r_x[:, 0, 0] = 1.0
    r_x[:, 1, 1], r_x[:, 1, 2], r_x[:, 2, 1], r_x[:, 2, 2] = np.cos(theta), -np.sin(theta), np.sin(theta), np.cos(theta)
    r_z = np.zeros((n, 3, 3))
    r_z[:, 0, 0], r_z[:, 0, 1], r_z[:, 1, 0], r_z[:, 1, 1] = np.cos(phi), -np.sin(phi), np.sin(phi), np.cos(phi)
    r_z[:, 2, 2] = 1.0
    return r_up @ r0 @ r_x @ r_z


@dataclass(frozen=True, slots=True)
class GroundTracks:
    """Tracked points on the ground: parallel (P,) arrays, sorted by frame, then track id.

    Attributes:
        frame: 1-based video frame.
        track_id: the tracker's id.
        east_m, north_m: local ENU position on the ground, m (the poses' origin).
        lat, lon: WGS84 of the same points.
        score: the tracker's confidence.
        fps: frames per second (times are ``(frame - 1) / fps``).
        num_frames: frames of the video (some may hold no point).
        origin_lat, origin_lon: WGS84 of the ENU origin.
        height_m: the plane the points were found on, m above the ground (1.7 for heads, as
            :func:`ground_tracks` does by default; 0 for points given on the ground). What was
            in view is judged on the same plane.
    """

    frame: np.ndarray
    track_id: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    score: np.ndarray
    fps: float
    num_frames: int
    origin_lat: float
    origin_lon: float
    height_m: float = 0.0

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def time_s(self) -> np.ndarray:
        """(P,) video time of each point, s."""
        return (self.frame - 1) / self.fps


@dataclass(frozen=True, slots=True, eq=False)
class Georeferenced:
    """Tracks on the ground with everything that put them there.

    Attributes:
        tracks: every tracked point on the ground.
        poses: the camera of every frame.
        start_utc: UTC time of the first frame, when known.
        assumed: the telemetry and camera values that were not given and had to be assumed
            (``heading_deg``, ``hfov_deg``, ``start_utc``, ...).
        telemetry_dialect: which telemetry format the poses came from.
        footprints_lonlat: (F, 32, 2) [lon, lat] of what each frame saw, counter-clockwise.
    """

    tracks: GroundTracks
    poses: FramePoses
    start_utc: datetime | None
    assumed: tuple[str, ...]
    telemetry_dialect: str
    footprints_lonlat: np.ndarray


def georeference(poses: FramePoses, frame: np.ndarray, uv: np.ndarray, height_m: float = HEAD_HEIGHT_M
                 ) -> np.ndarray:
    """(P, 2) east/north where the rays of pixels ``uv`` (P, 2) of 1-based frames ``frame`` (P,) meet
    the plane ``up = height_m``; rays at or above the horizon give NaN.

    >>> from crowdtrack.geo.camera import pixel_to_ground
    >>> k = Intrinsics.from_hfov(3840, 2160, 73.0)
    >>> p = FramePoses.from_arrays(k, 52.0, 17.0, *(np.array([v]) for v in (3.0, -2.0, 60.0, 30.0, -60.0, 1.0)),
    ...     fps=25.0)
    >>> uv = np.array([[100.0, 2000.0]])
    >>> bool(np.allclose(georeference(p, np.array([1]), uv), pixel_to_ground(k, p.pose(1), uv, HEAD_HEIGHT_M)))
    True
    """
    frame = np.asarray(frame, dtype=np.int64)
    if len(frame) and (frame.min() < 1 or frame.max() > len(poses)):
        raise InputError("tracks", f"frames {frame.min()}..{frame.max()} outside the telemetry's 1..{len(poses)}")
    intr, i = poses.intr, frame - 1
    cam = np.stack([(uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy, np.ones(len(uv))], axis=1)
    world = np.einsum("pij,pj->pi", poses.rotations()[i], cam)
    drop = poses.alt_m[i] - height_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where((world[:, 2] < 0) & (drop > 0), -drop / world[:, 2], np.nan)
    return np.stack([poses.east_m[i] + t * world[:, 0], poses.north_m[i] + t * world[:, 1]], axis=1)


def footprints(poses: FramePoses, max_range_m: float = 1000.0) -> np.ndarray:
    """(F, 32, 2) east/north polygons of the ground each frame sees, counter-clockwise.

    The batched form of :func:`crowdtrack.geo.camera.footprint` (8 border samples a side, each ray
    clipped at ``max_range_m`` from the point below the camera).
    """
    intr, border = poses.intr, image_border(poses.intr)
    cam = np.stack([(border[:, 0] - intr.cx) / intr.fx, (border[:, 1] - intr.cy) / intr.fy, np.ones(len(border))],
                   axis=1)
    world = np.einsum("fij,kj->fki", poses.rotations(), cam)
    return ground_reach(world, np.column_stack([poses.east_m, poses.north_m, poses.alt_m])[:, None, :], max_range_m)


def ground_to_pixel(poses: FramePoses, frame: np.ndarray, east_north: np.ndarray, height_m: float = HEAD_HEIGHT_M
                    ) -> np.ndarray:
    """(P, 2) pixels of ground points (P, 2) at ``height_m`` seen in 1-based frames ``frame`` (P,): the
    inverse of :func:`georeference` (points behind the camera give meaningless pixels)."""
    i = np.asarray(frame, dtype=np.int64) - 1
    rel = np.column_stack([east_north[:, 0] - poses.east_m[i], east_north[:, 1] - poses.north_m[i],
                           height_m - poses.alt_m[i]])
    cam = np.einsum("pji,pj->pi", poses.rotations()[i], rel)  # R^T (X - C)
    intr = poses.intr
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([intr.fx * cam[:, 0] / cam[:, 2] + intr.cx, intr.fy * cam[:, 1] / cam[:, 2] + intr.cy], 1)


def metres_per_degree(lat_deg: float) -> tuple[float, float]:
    """(east, north) metres per degree of longitude and latitude on WGS84 at ``lat_deg``: for the
    report's metre grid and quick checks, not for positions (those go through ``pymap3d``).

    >>> [round(v, 1) for v in metres_per_degree(52.4064)]
    [68054.4, 111275.1]
    """
    a, e2 = 6378137.0, 6.69437999014e-3
    s = math.sin(math.radians(lat_deg))
    r_n = a / math.sqrt(1 - e2 * s * s)
    r_m = a * (1 - e2) / (1 - e2 * s * s) ** 1.5
    return math.radians(1.0) * r_n * math.cos(math.radians(lat_deg)), math.radians(1.0) * r_m


def great_circle_m(lat1: np.ndarray | float, lon1: np.ndarray | float, lat2: np.ndarray | float,
                   lon2: np.ndarray | float) -> np.ndarray:
    """Distance on the sphere between WGS84 points, m (haversine, element-wise): for plausibility checks
    (a jump between telemetry rows, a map origin far from the flight), where 0.5 % does not matter.

    >>> round(float(great_circle_m(52.4, 16.9, 52.4, 17.9)) / 1000, 1)
    67.8
    """
    p1, p2 = np.radians(np.asarray(lat1, dtype=float)), np.radians(np.asarray(lat2, dtype=float))
    dlon = np.radians(np.asarray(lon2, dtype=float) - np.asarray(lon1, dtype=float))
    a = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dlon / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def nearest_m(lat: float, lon: float, path_lat: np.ndarray, path_lon: np.ndarray) -> float:
    """Distance from a point to the nearest of the points of a path (the drone's positions), m."""
    return float(np.min(great_circle_m(lat, lon, path_lat, path_lon)))


def poses_from_telemetry(telemetry: object, intr: Intrinsics, fps: float,
                         origin: tuple[float, float] | None = None) -> FramePoses:
    """The camera's poses from per-frame telemetry (``crowdtrack.io.telemetry.FrameTelemetry``: arrays
    ``lat, lon, alt_m, heading_deg, pitch_deg, roll_deg``), in ENU around ``origin`` (lat, lon;
    default: the first frame's fix)."""
    lat = np.asarray(telemetry.lat, dtype=float)  # type: ignore[attr-defined]
    lon = np.asarray(telemetry.lon, dtype=float)  # type: ignore[attr-defined]
    lat0, lon0 = origin if origin is not None else (float(lat[0]), float(lon[0]))
    east_north = enu(lat, lon, lat0, lon0)
    return FramePoses.from_arrays(intr, lat0, lon0, east_north[:, 0], east_north[:, 1],
                                  *(np.asarray(getattr(telemetry, k), dtype=float)
                                    for k in ("alt_m", "heading_deg", "pitch_deg", "roll_deg")), fps=fps)


def ground_tracks(frame: np.ndarray, track_id: np.ndarray, uv: np.ndarray, score: np.ndarray, poses: FramePoses,
                  height_m: float = HEAD_HEIGHT_M) -> GroundTracks:
    """Tracked image points (parallel (P,) arrays, ``uv`` (P, 2) px) on the ground, sorted by frame then
    id; points whose ray misses the ground (at or above the horizon) are dropped."""
    east_north = georeference(poses, frame, uv, height_m)
    keep = np.isfinite(east_north).all(axis=1)
    order = np.lexsort((track_id[keep], frame[keep]))
    en = east_north[keep][order]
    ll = lon_lat(en, poses.origin_lat, poses.origin_lon)
    frames, ids = np.asarray(frame, dtype=np.int64)[keep][order], np.asarray(track_id, dtype=np.int64)[keep][order]
    return GroundTracks(frames, ids, en[:, 0], en[:, 1], ll[:, 1], ll[:, 0],
                        np.asarray(score, dtype=float)[keep][order], poses.fps, len(poses), poses.origin_lat,
                        poses.origin_lon, height_m)


def lon_lat(east_north: np.ndarray, origin_lat: float, origin_lon: float) -> np.ndarray:
    """(..., 2) WGS84 [lon, lat] of local east/north metres (..., 2) on the ground around the origin:
    the one conversion out of ENU that everything here uses (``pymap3d``, heights 0).

    >>> lon_lat(np.array([[0.0, 0.0]]), 52.4, 16.9).round(9).tolist()
    [[16.9, 52.4]]
    """
    east_north = np.asarray(east_north, dtype=float)
    lat, lon, _ = pymap3d.enu2geodetic(east_north[..., 0], east_north[..., 1], np.zeros(east_north.shape[:-1]),
                                       origin_lat, origin_lon, 0.0)
    return np.stack([lon, lat], axis=-1)


def enu(lat: np.ndarray, lon: np.ndarray, origin_lat: float, origin_lon: float) -> np.ndarray:
    """(N, 2) local east/north metres of WGS84 points (N,) on the ground around the origin: the
    inverse of :func:`lon_lat`.

    >>> enu(np.array([52.4]), np.array([16.9]), 52.4, 16.9).tolist()
    [[0.0, 0.0]]
    """
    lat, lon = np.atleast_1d(np.asarray(lat, dtype=float)), np.atleast_1d(np.asarray(lon, dtype=float))
    east, north, _ = pymap3d.geodetic2enu(lat, lon, np.zeros(len(lat)), origin_lat, origin_lon, 0.0)
    return np.column_stack([east, north])
