"""The drone camera: a pinhole with a pose, between image pixels and local ground metres.

Conventions (also in ``docs/formats.md``, beside the camera file): the world is local ENU (east, north,
up) in metres with the ground plane at ``up = 0``; the camera frame is OpenCV's (x right, y down,
z forward); heading ``psi`` is clockwise from north, gimbal pitch ``theta`` is 0 at the horizon and
-90 at nadir, roll ``phi`` turns about the optical axis. The rotation from camera to ENU is
``R = R_up(-psi) R0 R_x(theta) R_z(phi)``, where ``R0`` looks north and level. At nadir the top of
the image points along the heading.

Pixel coordinates are continuous with pixel ``i`` covering ``[i, i + 1)``, so the principal point
of a W x H image is ``(W / 2, H / 2)`` and the centre of pixel ``(0, 0)`` is ``(0.5, 0.5)``
(OpenCV's integer-centred images are half a pixel off; ``to_opencv`` gives that shift).

Everything is vectorised over points; poses are one at a time (a frame has one pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import ConfigError, require

#: Height of a person's head above the ground, m: annotations mark heads, not feet.
HEAD_HEIGHT_M = 1.7


@dataclass(frozen=True, slots=True)
class Intrinsics:
    """Pinhole intrinsics of a rectilinear camera, px.

    >>> k = Intrinsics.from_hfov(3840, 2160, 73.0)
    >>> round(k.fx, 1), k.cx, k.cy
    (2594.7, 1920.0, 1080.0)
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        require(self, ("width", "height", "fx", "fy"), lambda v: v > 0, "> 0")
        require(self, ("cx", "cy"), lambda v: v == v, "a finite number")

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> Intrinsics:
        """Square pixels, centred principal point, ``f = (W / 2) / tan(HFOV / 2)``."""
        if not 0.0 < hfov_deg < 180.0:
            raise ConfigError("hfov_deg", f"must be in (0, 180), got {hfov_deg}")
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, width / 2.0, height / 2.0)

    @classmethod
    def from_focal(cls, width: int, height: int, focal_mm: float, sensor_width_mm: float) -> Intrinsics:
        """From a lens: ``f_px = f_mm * W / sensor_width_mm``."""
        if not (0 < focal_mm < math.inf and 0 < sensor_width_mm < math.inf):
            raise ConfigError("focal_mm", "focal length and sensor width must be > 0")
        f = focal_mm * width / sensor_width_mm
        return cls(width, height, f, f, width / 2.0, height / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, degrees."""
        return math.degrees(2.0 * math.atan(self.width / 2.0 / self.fx))

    def to_dict(self) -> dict[str, float | int]:
        """The fields, for ``camera.json``."""
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx,
                "cy": self.cy, "hfov_deg": self.hfov_deg}


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the camera is and where it looks.

    Attributes:
        east_m, north_m: position in local ENU, m.
        alt_m: height of the camera above the ground plane, m.
        heading_deg: clockwise from north.
        pitch_deg: gimbal pitch, 0 = horizon, -90 = nadir.
        roll_deg: about the optical axis.
    """

    east_m: float = 0.0
    north_m: float = 0.0
    alt_m: float = 100.0
    heading_deg: float = 0.0
    pitch_deg: float = -90.0
    roll_deg: float = 0.0

    @property
    def centre(self) -> np.ndarray:
        """Camera centre C in ENU, m."""
        return np.array([self.east_m, self.north_m, self.alt_m])

    def rotation(self) -> np.ndarray:
        """R, 3 x 3, from camera axes to ENU (its columns are the camera axes in ENU)."""
        psi, theta, phi = (math.radians(a) for a in (self.heading_deg, self.pitch_deg, self.roll_deg))
        r_up = np.array([[math.cos(psi), math.sin(psi), 0.0], [-math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        r0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        r_x = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(theta), -math.sin(theta)],
                        [0.0, math.sin(theta), math.cos(theta)]])
        r_z = np.array([[math.cos(phi), -math.sin(phi), 0.0], [math.sin(phi), math.cos(phi), 0.0], [0.0, 0.0, 1.0]])
        return r_up @ r0 @ r_x @ r_z


@dataclass(frozen=True, slots=True, eq=False)
class PosePath:
    """The camera's pose at every frame of a video, as parallel (F,) arrays of the :class:`Pose` fields.

    The simulator plans its flights as one (``crowdtrack.sim.flight.fly``) and the telemetry's
    poses are one (:class:`crowdtrack.geo.georef.FramePoses` holds it with the camera and the
    map's origin), so both index the same arrays the same way.

    Attributes:
        east_m, north_m: camera position in local ENU, m.
        alt_m: camera height above the ground plane, m.
        heading_deg, pitch_deg, roll_deg: as in :class:`Pose`.
        fps: frames per second of the video.
    """

    east_m: np.ndarray
    north_m: np.ndarray
    alt_m: np.ndarray
    heading_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    fps: float

    def __post_init__(self) -> None:
        n = np.shape(self.east_m)
        for name in ("north_m", "alt_m", "heading_deg", "pitch_deg", "roll_deg"):
            if np.shape(getattr(self, name)) != n or len(n) != 1:
                raise ValueError(f"{name} has shape {np.shape(getattr(self, name))}, expected {n}")

    def __len__(self) -> int:
        return len(self.east_m)

    def at(self, index: int) -> Pose:
        """The pose of 0-based frame ``index``.

        >>> PosePath(*(np.zeros(2) for _ in range(2)), np.full(2, 60.0), *(np.zeros(2) for _ in range(3)), 25.0).at(1)
        Pose(east_m=0.0, north_m=0.0, alt_m=60.0, heading_deg=0.0, pitch_deg=0.0, roll_deg=0.0)
        """
        return Pose(float(self.east_m[index]), float(self.north_m[index]), float(self.alt_m[index]),
                    float(self.heading_deg[index]), float(self.pitch_deg[index]), float(self.roll_deg[index]))


def project(intr: Intrinsics, pose: Pose, enu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(N, 2)`` of ENU points ``(N, 3)``, and ``(N,)`` depth along the optical axis, m.

    Points behind the camera get depth <= 0 (their pixels are meaningless).

    >>> uv, depth = project(Intrinsics.from_hfov(3840, 2160, 73.0), Pose(alt_m=60.0), np.array([[0.0, 0.0, 0.0]]))
    >>> uv.round(9).tolist(), depth.tolist()
    ([[1920.0, 1080.0]], [60.0])
    """
    cam = (enu - pose.centre) @ pose.rotation()  # rows: R^T (X - C)
    depth = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([intr.fx * cam[:, 0] / depth + intr.cx, intr.fy * cam[:, 1] / depth + intr.cy], axis=1)
    return uv, depth


def in_view(intr: Intrinsics, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(N,) bool: pixels ``uv`` (N, 2) of points in front of the camera (``depth`` > 0) inside the image.

    >>> in_view(Intrinsics.from_hfov(4, 2, 90.0), np.array([[0.0, 0.0], [4.0, 1.0]]), np.array([1.0, 1.0])).tolist()
    [True, False]
    """
    return (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < intr.width) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height)


def pixel_rays(intr: Intrinsics, pose: Pose, uv: np.ndarray) -> np.ndarray:
    """(N, 3) ENU directions of the rays through pixels ``uv`` (N, 2), unnormalised (camera z = 1)."""
    rays = np.stack([(uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy, np.ones(len(uv))], axis=1)
    return rays @ pose.rotation().T


def pixel_to_ground(intr: Intrinsics, pose: Pose, uv: np.ndarray, height_m: float = 0.0) -> np.ndarray:
    """(N, 2) east/north where the rays of pixels ``uv`` meet the plane ``up = height_m``.

    Rays at or above the horizon (or above the plane) give NaN.

    >>> k = Intrinsics.from_hfov(3840, 2160, 73.0)
    >>> pixel_to_ground(k, Pose(alt_m=60.0), np.array([[3840.0, 1080.0]])).round(3).tolist()
    [[44.398, 0.0]]
    """
    world = pixel_rays(intr, pose, uv)
    drop = pose.alt_m - height_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where((world[:, 2] < 0) & (drop > 0), -drop / world[:, 2], np.nan)
    return np.stack([pose.east_m + t * world[:, 0], pose.north_m + t * world[:, 1]], axis=1)


def plane_homography(intr: Intrinsics, pose: Pose, height_m: float = 0.0) -> np.ndarray:
    """3 x 3 map from ``(east, north, 1)`` on the plane ``up = height_m`` to homogeneous pixels."""
    r_t = pose.rotation().T
    offset = r_t @ (np.array([0.0, 0.0, height_m]) - pose.centre)
    return intr.matrix @ np.column_stack([r_t[:, 0], r_t[:, 1], offset])


def to_opencv() -> np.ndarray:
    """3 x 3 shift from our pixel coordinates to OpenCV's integer-centred ones (half a pixel)."""
    return np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]])


def footprint(intr: Intrinsics, pose: Pose, max_range_m: float = 1000.0) -> np.ndarray:
    """(K, 2) east/north polygon of the ground the image sees, counter-clockwise.

    The image border is sampled (8 points per side) and each ray is clipped at ``max_range_m``
    from the point below the camera, so an oblique view that reaches the horizon stays finite.
    """
    world = pixel_rays(intr, pose, image_border(intr))
    return ground_reach(world, np.array([pose.east_m, pose.north_m, pose.alt_m]), max_range_m)


def image_border(intr: Intrinsics, per_side: int = 8) -> np.ndarray:
    """(4 * per_side, 2) pixels around the image's edge, from the top-left corner along the top.

    >>> image_border(Intrinsics.from_hfov(4, 2, 90.0), 1).tolist()
    [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]]
    """
    w, h, n = intr.width, intr.height, per_side
    s = np.linspace(0.0, 1.0, n + 1)[:-1]
    return np.concatenate([np.stack([s * w, np.zeros(n)], 1), np.stack([np.full(n, w), s * h], 1),
                           np.stack([(1 - s) * w, np.full(n, h)], 1), np.stack([np.zeros(n), (1 - s) * h], 1)])


def ground_reach(world: np.ndarray, centre: np.ndarray, max_range_m: float) -> np.ndarray:
    """(..., K, 2) counter-clockwise east/north where rays ``world`` (..., K, 3) from cameras at
    ``centre`` (..., 1, 3) or (3,) (east, north, height) meet the ground, each clipped at ``max_range_m`` from
    the point below its camera (rays at or above the horizon reach that far)."""
    horizontal = np.hypot(world[..., 0], world[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(world[..., 2] < 0, centre[..., 2] * horizontal / -world[..., 2], np.inf)
        scale = np.minimum(reach, max_range_m) / np.where(horizontal > 0, horizontal, 1.0)
    return counter_clockwise(np.stack([centre[..., 0] + world[..., 0] * scale,
                                       centre[..., 1] + world[..., 1] * scale], axis=-1))


def counter_clockwise(rings: np.ndarray) -> np.ndarray:
    """Polygons (..., K, 2) with their vertices reversed where they run clockwise (the shoelace sum's
    sign), as RFC 7946 wants exterior rings; x east and y north, or lon and lat.

    >>> counter_clockwise(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])).tolist()
    [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]
    """
    x, y = rings[..., 0], rings[..., 1]
    area2 = np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)
    return np.where((area2 >= 0)[..., None, None], rings, rings[..., ::-1, :])
