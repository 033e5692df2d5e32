"""Geo-referenced tracks as files GIS tools open: GeoJSON (RFC 7946) and CSV.

RFC 7946 fixes what these files must look like: WGS84 only (no ``crs`` member), positions as
``[longitude, latitude]`` (the order people swap most), closed polygon rings with the exterior
counter-clockwise. Coordinates get 7 decimals (about 1 cm). Each tracked point is a feature
with its track id, frame, UTC time and speed, so QGIS's temporal controller can animate the
crowd; each track is also one LineString. Files are written as text row by row from arrays:
``json.dumps`` of a million-feature dict takes several times longer and its memory.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from crowdtrack.geo.georef import FramePoses, GroundTracks

#: Time of frame 1 when the telemetry gives no absolute time (the outputs then list it as assumed).
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def iso_times(time_s: np.ndarray, start_utc: datetime | None) -> np.ndarray:
    """ISO 8601 UTC strings, to the millisecond, of video times ``time_s`` after ``start_utc``.

    >>> iso_times(np.array([0.0, 1.25]), datetime(2026, 5, 1, 12, 0, tzinfo=UTC)).tolist()
    ['2026-05-01T12:00:00.000Z', '2026-05-01T12:00:01.250Z']
    """
    start = (start_utc or EPOCH).astimezone(UTC).replace(tzinfo=None)
    stamps = np.datetime64(start, "us") + np.round(np.asarray(time_s) * 1e6).astype("timedelta64[us]")
    return np.char.add(np.datetime_as_string(stamps, unit="ms"), "Z")


def _collection(features: Iterable[str], about: dict | None) -> Iterator[str]:
    """The collection's text; ``about`` becomes a foreign member ``"crowdtrack"`` (RFC 7946 6.1 allows
    them), so that the file itself says what was assumed in making it."""
    head = f', "crowdtrack": {json.dumps(about, allow_nan=False)}' if about else ""
    yield f'{{"type": "FeatureCollection"{head}, "features": [\n'
    first = True
    for feature in features:
        yield ("" if first else ",\n") + feature
        first = False
    yield "\n]}\n"


def _write(path: Path, features: Iterable[str], about: dict | None = None) -> Path:
    tmp = path.with_suffix(path.suffix + ".part")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.writelines(_collection(features, about))
    tmp.replace(path)  # a reader never sees half a file
    return path


def _position(lon: float, lat: float) -> str:
    return f"[{lon:.7f}, {lat:.7f}]"


def _ring(lon: np.ndarray, lat: np.ndarray) -> str:
    """A closed ring (the first position repeated at the end), in the order given."""
    return "[" + ", ".join(_position(a, b) for a, b in zip([*lon, lon[0]], [*lat, lat[0]], strict=True)) + "]"


def point_features(tracks: GroundTracks, speed_mps: np.ndarray, start_utc: datetime | None) -> Iterator[str]:
    """One Point feature per tracked point (``speed_mps`` (P,), NaN where unknown: written as null)."""
    times = iso_times(tracks.time_s, start_utc)
    speeds = np.where(np.isfinite(speed_mps), np.round(speed_mps, 3), np.nan).tolist()
    for lon, lat, tid, frame, t, v in zip(tracks.lon.tolist(), tracks.lat.tolist(), tracks.track_id.tolist(),
                                          tracks.frame.tolist(), times.tolist(), speeds, strict=True):
        yield (f'{{"type": "Feature", "geometry": {{"type": "Point", "coordinates": {_position(lon, lat)}}}, '
               f'"properties": {{"track_id": {tid}, "frame": {frame}, "time": "{t}", '
               f'"speed_mps": {"null" if v != v else v}}}}}')


def track_features(tracks: GroundTracks, start_utc: datetime | None) -> Iterator[str]:
    """One LineString feature per track of two points or more, with its time span and ground length."""
    if len(tracks) == 0:
        return
    order = np.lexsort((tracks.frame, tracks.track_id))
    ids = tracks.track_id[order]
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(ids)]
    step = np.hypot(np.diff(tracks.east_m[order]), np.diff(tracks.north_m[order]))
    length = np.r_[0.0, np.cumsum(step)]
    times = iso_times(tracks.time_s[order][np.r_[starts, ends - 1]], start_utc).reshape(2, -1)
    lon, lat, frame = tracks.lon[order], tracks.lat[order], tracks.frame[order]
    for k, (a, b) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        if b - a < 2:
            continue
        coords = ", ".join(_position(x, y) for x, y in zip(lon[a:b].tolist(), lat[a:b].tolist(), strict=True))
        yield (f'{{"type": "Feature", "geometry": {{"type": "LineString", "coordinates": [{coords}]}}, '
               f'"properties": {{"track_id": {int(ids[a])}, "first_frame": {int(frame[a])}, '
               f'"last_frame": {int(frame[b - 1])}, "start_time": "{times[0, k]}", "end_time": "{times[1, k]}", '
               f'"length_m": {length[b - 1] - length[a]:.2f}}}}}')


def write_tracks_geojson(path: Path, tracks: GroundTracks, speed_mps: np.ndarray, start_utc: datetime | None,
                         about: dict | None = None) -> Path:
    """``tracks.geojson``: every point (animatable) and every track's line; ``about`` (e.g. what was
    assumed) is written as the collection's ``"crowdtrack"`` member."""
    from itertools import chain

    return _write(path, chain(point_features(tracks, speed_mps, start_utc), track_features(tracks, start_utc)),
                  about)


def write_drone_geojson(path: Path, poses: FramePoses, rings: np.ndarray, every: int,
                        start_utc: datetime | None, about: dict | None = None) -> Path:
    """``drone.geojson``: the drone's path (one LineString; a Point for one frame) and the camera's footprint every
    ``every`` frames (Polygons from ``rings`` (F, K, 2) lon/lat, counter-clockwise)."""
    lat, lon = poses.lat_lon()
    times = iso_times(np.arange(len(poses)) / poses.fps, start_utc)
    path_coords = ", ".join(_position(a, b) for a, b in zip(lon.tolist(), lat.tolist(), strict=True))
    geometry = (f'{{"type": "LineString", "coordinates": [{path_coords}]}}' if len(poses) > 1 else  # RFC 7946
                f'{{"type": "Point", "coordinates": {path_coords}}}')  # a line needs two positions
    features = [f'{{"type": "Feature", "geometry": {geometry}, '
                f'"properties": {{"kind": "drone_path", "start_time": "{times[0]}", "end_time": "{times[-1]}"}}}}']
    for i in range(0, len(poses), every):  # one polygon a second: a loop over seconds, not points
        features.append(f'{{"type": "Feature", "geometry": {{"type": "Polygon", "coordinates": '
                        f'[{_ring(rings[i, :, 0], rings[i, :, 1])}]}}, "properties": {{"kind": "footprint", '
                        f'"frame": {i + 1}, "time": "{times[i]}", "altitude_m": {poses.alt_m[i]:.2f}}}}}')
    return _write(path, features, about)


def write_features(path: Path, features: list[dict], about: dict | None = None) -> Path:
    """A small FeatureCollection given as dicts (density cells, counting lines, zones)."""
    return _write(path, (json.dumps(f, allow_nan=False) for f in features), about)


def write_tracks_csv(path: Path, tracks: GroundTracks, speed_mps: np.ndarray, start_utc: datetime | None) -> Path:
    """``tracks.csv``: ``track_id,frame,time_utc,lat,lon,east_m,north_m,speed_mps`` for pandas or kepler.gl."""
    times = iso_times(tracks.time_s, start_utc)
    tmp = path.with_suffix(".csv.part")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write("track_id,frame,time_utc,lat,lon,east_m,north_m,speed_mps\n")
        fh.writelines(f"{i},{f},{t},{a:.7f},{b:.7f},{e:.3f},{n:.3f},{'' if v != v else round(v, 3)}\n"
                      for i, f, t, a, b, e, n, v in zip(tracks.track_id.tolist(), tracks.frame.tolist(),
                                                        times.tolist(), tracks.lat.tolist(), tracks.lon.tolist(),
                                                        tracks.east_m.tolist(), tracks.north_m.tolist(),
                                                        np.asarray(speed_mps, dtype=float).tolist(), strict=True))
    tmp.replace(path)
    return path
