"""GeoJSON and CSV exports: RFC 7946's order and rings, one feature per point and per track."""

from __future__ import annotations

import csv
import json
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.georef import FramePoses, footprints, ground_tracks
from crowdtrack.io.geo_files import write_drone_geojson, write_tracks_csv, write_tracks_geojson

LAT0, LON0 = 52.4064, 16.9252


def small_case() -> tuple[FramePoses, object]:
    n = 50
    t = np.arange(n) / 25.0
    poses = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), LAT0, LON0, 2.0 * t, np.zeros(n),
        np.full(n, 50.0),
                       np.full(n, 30.0), np.full(n, -90.0), np.zeros(n), fps=25.0)
    frame = np.repeat(np.arange(1, n + 1), 2)[:-1]  # track 2 misses the last frame
    ids = np.tile([1, 2], n)[:-1]
    uv = np.column_stack([900.0 + 4.0 * frame, np.where(ids == 1, 500.0, 700.0)])
    frame = np.r_[frame, 10]
    ids = np.r_[ids, 3]  # a one-point track: a Point, no LineString
    uv = np.vstack([uv, [[100.0, 100.0]]])
    return poses, ground_tracks(frame, ids, uv, np.full(len(frame), 0.9), poses)


def shoelace(ring: list[list[float]]) -> float:
    x, y = np.array(ring).T
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_tracks_geojson_has_lon_lat_points_and_lines(tmp_path: Path) -> None:
    poses, tracks = small_case()
    speed = np.full(len(tracks), 1.25)
    speed[0] = np.nan
    doc = json.loads(write_tracks_geojson(tmp_path / "t.geojson", tracks, speed,
                                          datetime(2026, 6, 1, 10, 0, tzinfo=UTC)).read_text())
    assert doc["type"] == "FeatureCollection" and "crs" not in doc
    points = [f for f in doc["features"] if f["geometry"]["type"] == "Point"]
    lines = [f for f in doc["features"] if f["geometry"]["type"] == "LineString"]
    assert len(points) == len(tracks) and sorted(f["properties"]["track_id"] for f in lines) == [1, 2]
    lon, lat = np.array([f["geometry"]["coordinates"] for f in points]).T
    np.testing.assert_allclose(lon, tracks.lon, atol=1e-7)  # [lon, lat], not the other way round
    np.testing.assert_allclose(lat, tracks.lat, atol=1e-7)
    assert abs(lon - LON0).max() < 0.01 and abs(lat - LAT0).max() < 0.01
    first = points[0]["properties"]
    assert first["time"] == "2026-06-01T10:00:00.000Z" and first["speed_mps"] is None
    assert points[-1]["properties"]["time"] == "2026-06-01T10:00:01.960Z"
    line = next(f for f in lines if f["properties"]["track_id"] == 2)
    assert line["properties"]["first_frame"] == 1 and line["properties"]["last_frame"] == 49
    assert len(line["geometry"]["coordinates"]) == 49


def test_footprints_are_closed_counter_clockwise_rings(tmp_path: Path) -> None:
    poses, _ = small_case()
    rings_en = footprints(poses)
    from pymap3d import enu2geodetic

    lat, lon, _ = enu2geodetic(rings_en[..., 0], rings_en[..., 1], 0 * rings_en[..., 0], LAT0, LON0, 0.0)
    doc = json.loads(write_drone_geojson(tmp_path / "d.geojson", poses, np.stack([lon, lat], -1), 25, None)
                     .read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds == ["drone_path", "footprint", "footprint"]
    for f in doc["features"][1:]:
        ring = f["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1] and len(ring) == 33
        assert shoelace(ring) > 0
    assert doc["features"][2]["properties"]["frame"] == 26
    assert doc["features"][0]["properties"]["start_time"] == "1970-01-01T00:00:00.000Z"


def test_csv_has_one_row_per_point(tmp_path: Path) -> None:
    _, tracks = small_case()
    rows = list(csv.DictReader(open(write_tracks_csv(tmp_path / "t.csv", tracks, np.full(len(tracks), np.nan),
                                                     None))))
    assert len(rows) == len(tracks) and rows[0]["speed_mps"] == ""
    np.testing.assert_allclose([float(r["east_m"]) for r in rows], tracks.east_m, atol=1e-3)
