"""The live map's geometry: every frame's camera pose from the telemetry, read as ``crowdtrack geo``
reads it, and the zones and lines around the same origin (:mod:`crowdtrack.jobs.live`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdtrack.geo.georef import FramePoses, georeference, lon_lat
from crowdtrack.geo.live_counts import LiveZone


@dataclass(frozen=True, slots=True, eq=False)
class LiveGeo:
    """What maps a frame's points to the ground: the poses of every frame the telemetry covers."""

    poses: FramePoses
    height_m: float
    footprints_lonlat: np.ndarray  # (F, 32, 2)
    zones: tuple[LiveZone, ...]
    zone_rings: tuple[list, ...]  # [lon, lat] rings for the page
    line_coords: tuple[list, ...]
    drone_lat: np.ndarray  # (F,)
    drone_lon: np.ndarray

    def map(self, frame: int, xy: np.ndarray) -> np.ndarray | None:
        """(K, 2) east/north of the points of 1-based ``frame`` (NaN where a ray misses), or None beyond
        the telemetry."""
        if not 1 <= frame <= len(self.poses):
            return None
        return georeference(self.poses, np.full(len(xy), frame), np.asarray(xy, dtype=float).reshape(-1, 2),
                            self.height_m)


def live_geo(source: str, telemetry: Path, camera: Path | None, options: object, shapes: object | None,
             frame_count: int, fps: float, size: tuple[int, int] | None, lines: Path | None = None) -> LiveGeo:
    """The poses of the flight for the live map, read as ``crowdtrack geo`` reads them (the camera file,
    or one beside the source, or ``--hfov``; the telemetry aligned to the frames); a live stream, whose
    length is unknown, gets as many frames as the log covers.

    A stream skips the checks a file gets before its first frame, so the ones that need no video are
    made here: a camera origin and lines (``shapes``, read from ``lines``) far from the flight, and
    positions that jump faster than a drone flies.
    """
    from crowdtrack.geo.georef import footprints, poses_from_telemetry
    from crowdtrack.io.telemetry import read_telemetry
    from crowdtrack.jobs.georeference import (
        VideoFacts,
        aligned_poses,
        camera_for,
        check_near_flight,
        find_camera,
        telemetry_frames,
    )

    hfov = options.hfov_deg  # type: ignore[attr-defined]
    camera = camera or (find_camera(source) if hfov is None else None)
    width, height = size or (None, None)
    cam = camera_for(camera, VideoFacts(frame_count, fps, width, height), hfov)
    tel = read_telemetry(telemetry, options.telemetry_format)  # type: ignore[attr-defined]
    check_near_flight(cam, camera, shapes, lines, tel.lat, tel.lon)  # type: ignore[arg-type]
    frames = aligned_poses(tel, frame_count or telemetry_frames(tel, fps, options.offset_s),  # type: ignore
                           fps, options)  # type: ignore[arg-type]
    origin = (cam.origin_lat, cam.origin_lon) if cam.origin_lat is not None and cam.origin_lon is not None else None
    poses = poses_from_telemetry(frames, cam.intr, fps, origin)
    given = options.head_height_m  # type: ignore[attr-defined]
    lat0, lon0 = poses.origin_lat, poses.origin_lon
    zones = tuple(LiveZone(z.name, z.enu(lat0, lon0)) for z in (shapes.zones if shapes else ()))  # type: ignore
    rings = tuple([[lon, lat] for lat, lon in z.points] for z in (shapes.zones if shapes else ()))  # type: ignore
    coords = tuple([[ln.a[1], ln.a[0]], [ln.b[1], ln.b[0]]] for ln in (shapes.lines if shapes else ()))  # type: ignore
    return LiveGeo(poses, cam.head_height_m if given is None else given, lon_lat(footprints(poses), lat0, lon0),
                   zones, rings, coords, *poses.lat_lon())
