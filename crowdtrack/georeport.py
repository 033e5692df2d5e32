"""From tracks in pixels to the map: the files of ``crowdtrack geo`` and the report page.

Joins the pieces: the tracks (MOT), the drone's telemetry aligned to the video's frames, the
camera, the batched ray-ground intersection, the analytics, the GeoJSON/CSV exports and the
offline HTML report. ``crowdtrack track --telemetry`` calls it after tracking; ``crowdtrack geo``
calls it on tracks made before.

What the video itself does not say is looked up in this order: the options, the
``summary.json`` that ``crowdtrack track`` writes beside ``tracks.txt`` (the source's fps and
frame size), then a ``seqinfo.ini`` beside the telemetry (MOT and ``crowdtrack sim`` folders).
Every value that had to be assumed (heading, pitch, field of view, start time) is listed in
``geo_summary.json`` and shown in the report.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.georef import FramePoses, GroundTracks, ground_tracks, poses_from_telemetry
from crowdtrack.io.camera_file import CameraFile

#: The report's footprint is redrawn this often (the exports keep ``footprint_every_s``): a
#: climbing drone's view grows visibly within a second.
REPORT_FOOTPRINT_EVERY_S = 0.2


@dataclass(frozen=True, slots=True)
class GeoOptions:
    """How to geo-reference and summarise (the ``crowdtrack geo`` options).

    Attributes:
        telemetry_format: ``auto`` or a dialect of ``crowdtrack.io.telemetry.read_telemetry``.
        offset_s: telemetry time of the video's first frame (a manual sync).
        heading_deg, pitch_deg, roll_deg: override (or supply, when the file lacks them) the angles.
        hfov_deg: horizontal field of view without a camera file.
        start_utc: UTC time of the first frame, when the telemetry gives none.
        footprint_every_s: one footprint polygon in the exports per this many seconds.
        cell_m: side of the density grid's cells, m.
        bin_s: time bins of the counting lines, s.
        min_frames: points a track must stay on a line's new side for a crossing to count.
        tile_url: an optional map tile URL template for the report (none: an offline metre grid).
        raster, raster_bounds: an optional local background picture for the report (north-up PNG
            or JPEG) and its (south, west, north, east) in degrees.
        head_height_m: height above the ground of the points (None: the camera file's, else 1.7 m,
            since annotations and tracks mark heads; 0 for feet).
    """

    telemetry_format: str = "auto"
    offset_s: float = 0.0
    heading_deg: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    hfov_deg: float | None = None
    start_utc: datetime | None = None
    footprint_every_s: float = 1.0
    cell_m: float = 2.0
    bin_s: float = 10.0
    min_frames: int = 3
    tile_url: str | None = None
    raster: Path | None = None
    raster_bounds: tuple[float, float, float, float] | None = None
    head_height_m: float | None = None

    def __post_init__(self) -> None:
        if (self.raster is None) != (self.raster_bounds is None):
            raise ConfigError("--raster", "give the background image and its bounds (--raster-bounds) together")
        if self.head_height_m is not None and not 0 <= self.head_height_m < 10:
            raise ConfigError("--head-height", f"must be in [0, 10) m, got {self.head_height_m}")


@dataclass(frozen=True, slots=True)
class VideoFacts:
    """What the geo-referencing needs to know of the video: frames, rate and image size."""

    num_frames: int
    fps: float
    width: int | None = None
    height: int | None = None
    assumed: tuple[str, ...] = field(default=())


def video_facts(tracks_path: Path, telemetry_path: Path, *, num_frames: int | None = None, fps: float | None = None,
                frame_size: tuple[int, int] | None = None) -> VideoFacts:
    """The video's frame count, fps and size from the options, ``summary.json`` or ``seqinfo.ini``.

    Raises:
        InputError: when no source gives the frame rate, or a ``seqinfo.ini`` beside the
            telemetry is unreadable.
    """
    from crowdtrack.io.sequences import read_seqinfo

    summary = _read_json(tracks_path.parent / "summary.json")
    seqinfo = telemetry_path.parent / "seqinfo.ini"
    info = read_seqinfo(seqinfo) if seqinfo.is_file() else None
    fps = fps or summary.get("source_fps") or (info.frame_rate if info else None)
    if not fps:
        raise InputError(tracks_path, "the video's frame rate is unknown: give --fps (no summary.json or "
                                      "seqinfo.ini beside the files)")
    size = frame_size or summary.get("frame_size") or (
        (info.width, info.height) if info and info.width and info.height else None)
    frames = num_frames or summary.get("frames") or (info.length if info else None)
    return VideoFacts(int(frames or 0), float(fps), *(size if size else (None, None)))


def _read_json(path: Path) -> dict:
    """A ``summary.json`` as a dict; an unreadable one is as good as none (it only fills defaults)."""
    try:
        doc = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return doc if isinstance(doc, dict) else {}


def camera_for(camera_path: Path | None, facts: VideoFacts, hfov_deg: float | None) -> CameraFile:
    """The camera file's intrinsics (and origin, for sim clips), or a field of view on the video's size."""
    from crowdtrack.io.camera_file import read_camera

    if camera_path is not None:
        return read_camera(camera_path)
    if facts.width is None or facts.height is None:
        raise ConfigError("--camera", "give a camera file (or --hfov with a summary.json that knows the frame size)")
    if hfov_deg is None:
        raise ConfigError("--camera", "give a camera file or the horizontal field of view (--hfov)")
    return CameraFile(Intrinsics.from_hfov(facts.width, facts.height, hfov_deg))


@dataclass(frozen=True, slots=True)
class Georeferenced:
    """Tracks on the ground with everything that put them there."""

    tracks: GroundTracks
    poses: FramePoses
    start_utc: datetime | None
    assumed: tuple[str, ...]
    telemetry_dialect: str


def georeference_files(tracks_path: Path, telemetry_path: Path, camera_path: Path | None, facts: VideoFacts,
                       options: GeoOptions) -> Georeferenced:
    """Read the tracks, the telemetry and the camera, align them and put every point on the ground."""
    from crowdtrack.io.mot import read_mot
    from crowdtrack.io.telemetry import align, read_telemetry

    table = read_mot(tracks_path, what="tracks")
    cam = camera_for(camera_path, facts, options.hfov_deg)
    origin = (cam.origin_lat, cam.origin_lon) if cam.origin_lat is not None and cam.origin_lon is not None else None
    tel = read_telemetry(telemetry_path, options.telemetry_format)
    num_frames = max(facts.num_frames, int(table.frame.max()) if len(table) else 0)
    if num_frames == 0:
        raise InputError(tracks_path, "no frames: the tracks are empty and the frame count is unknown (--frames)")
    frames = align(tel, num_frames, facts.fps, offset_s=options.offset_s, heading_deg=options.heading_deg,
                   pitch_deg=options.pitch_deg, roll_deg=options.roll_deg)
    poses = poses_from_telemetry(frames, cam.intr, facts.fps, origin)
    height = cam.head_height_m if options.head_height_m is None else options.head_height_m
    ground = ground_tracks(table.frame, table.id, table.xy, table.conf, poses, height)
    start = options.start_utc or frames.start_utc
    assumed = (*frames.assumed, *(("hfov_deg",) if camera_path is None else ()))
    if options.start_utc is not None:
        assumed = tuple(a for a in assumed if a != "start_utc")
    elif tel.dialect.startswith("dji-srt") and frames.start_utc is not None:
        assumed = (*assumed, "start_utc_zone")  # DJI subtitles give the phone's local time, read as UTC
    return Georeferenced(ground, poses, start, assumed, tel.dialect)


def options_dict(options: GeoOptions) -> dict:
    """The options as JSON-able values, for ``geo_summary.json``."""
    doc = asdict(options)
    doc["start_utc"] = options.start_utc.isoformat() if options.start_utc else None
    doc["raster"] = str(options.raster) if options.raster else None
    return doc


def lon_lat(east_north: np.ndarray, poses: FramePoses) -> np.ndarray:
    """(..., 2) [lon, lat] of ENU east/north (..., 2) around the poses' origin."""
    import pymap3d

    lat, lon, _ = pymap3d.enu2geodetic(east_north[..., 0], east_north[..., 1], np.zeros(east_north.shape[:-1]),
                                       poses.origin_lat, poses.origin_lon, 0.0)
    return np.stack([lon, lat], axis=-1)


@dataclass(frozen=True, slots=True, eq=False)
class Analytics:
    """Everything computed on the ground, for the files and the page."""

    counts: object  # analytics.PeopleCounts
    speeds: object  # analytics.Speeds
    histogram: object  # analytics.SpeedHistogram
    density: object  # analytics.DensityGrid
    lines: tuple
    zones: tuple


def analyse(geo: Georeferenced, options: GeoOptions, lines_path: Path | None) -> Analytics:
    """Counts, speeds, density and flow, and the counting lines and zones of ``lines_path``."""
    from crowdtrack.geo.analytics import count_people, ground_speeds, speed_histogram
    from crowdtrack.geo.density import DensityConfig, density_grid
    from crowdtrack.geo.lines import LineConfig, count_lines, zone_stats
    from crowdtrack.io.zones import read_lines_and_zones

    speeds = ground_speeds(geo.tracks)
    shapes = read_lines_and_zones(lines_path) if lines_path is not None else None
    line_config = LineConfig(min_frames=options.min_frames, bin_s=options.bin_s)
    return Analytics(count_people(geo.tracks), speeds, speed_histogram(speeds),
                     density_grid(geo.tracks, geo.poses, speeds, DensityConfig(cell_m=options.cell_m)),
                     count_lines(geo.tracks, geo.poses, shapes.lines, line_config) if shapes else (),
                     zone_stats(geo.tracks, geo.poses, shapes.zones) if shapes else ())


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def density_features(stats: Analytics) -> list[dict]:
    """One Polygon per observed density cell with its persons/m2, observed seconds and mean flow."""
    grid = stats.density
    observed = np.isfinite(grid.density)
    rings = grid.rings(observed)
    values = [grid.density[observed], grid.observed_s[observed], grid.flow_east_mps[observed],
              grid.flow_north_mps[observed], grid.count[observed]]
    return [{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [np.round(ring, 7).tolist()]},
             "properties": {"persons_per_m2": round(float(d), 4), "observed_s": round(float(s), 2),
                            "flow_east_mps": _finite(e), "flow_north_mps": _finite(n), "points": int(c)}}
            for ring, d, s, e, n, c in zip(rings, *values, strict=True)]


def line_zone_features(stats: Analytics, poses: FramePoses) -> list[dict]:
    """Counting lines (LineStrings with in/out/net per bin) and zones (Polygons with visitors, dwell)."""
    features = []
    for line in stats.lines:
        ends = lon_lat(np.stack([line.a_m, line.b_m]), poses)
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": ends.tolist()},
                         "properties": {"kind": "counting_line", "name": line.name, "in": line.in_total,
                                        "out": line.out_total, "net": line.net, "bin_s": line.bin_s,
                                        "bin_in": line.bin_in.tolist(), "bin_out": line.bin_out.tolist(),
                                        "observed_fraction": round(line.observed_fraction, 4),
                                        "in_side": "left of the first point -> second point"}})
    for zone in stats.zones:
        ring = lon_lat(zone.polygon_m, poses)
        area2 = np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1) * ring[:, 1])
        ring = ring if area2 > 0 else ring[::-1]  # RFC 7946: exterior rings counter-clockwise
        features.append({"type": "Feature", "geometry": {"type": "Polygon",
                                                         "coordinates": [[*ring.tolist(), ring[0].tolist()]]},
                         "properties": {"kind": "zone", "name": zone.name, "unique_visitors": zone.unique_visitors,
                                        "mean_dwell_s": _finite(zone.mean_dwell_s),
                                        "peak_occupancy": int(zone.occupancy.max(initial=0)),
                                        "area_m2": round(zone.area_m2, 2),
                                        "observed_fraction": round(zone.observed_fraction, 4)}})
    return features


def write_files(geo: Georeferenced, stats: Analytics, out_dir: Path, options: GeoOptions) -> list[str]:
    """The GeoJSON and CSV files; returns their names."""
    from crowdtrack.geo import export
    from crowdtrack.geo.georef import footprints

    every = max(1, round(options.footprint_every_s * geo.poses.fps))
    rings = lon_lat(footprints(geo.poses), geo.poses)
    speed = stats.speeds.speed_mps
    about = {"assumed": list(geo.assumed), "telemetry_dialect": geo.telemetry_dialect}
    export.write_tracks_geojson(out_dir / "tracks.geojson", geo.tracks, speed, geo.start_utc, about)
    export.write_tracks_csv(out_dir / "tracks.csv", geo.tracks, speed, geo.start_utc)
    export.write_drone_geojson(out_dir / "drone.geojson", geo.poses, rings, every, geo.start_utc, about)
    export.write_features(out_dir / "density.geojson", density_features(stats))
    names = ["tracks.geojson", "tracks.csv", "drone.geojson", "density.geojson"]
    if stats.lines or stats.zones:
        export.write_features(out_dir / "lines_zones.geojson", line_zone_features(stats, geo.poses))
        names.append("lines_zones.geojson")
    return names


def _round(values: np.ndarray, digits: int) -> list:
    """Rounded values as a list, NaN and infinities as None (JSON has neither)."""
    rounded = np.round(np.asarray(values, dtype=float), digits)
    return np.where(np.isfinite(rounded), rounded, None).tolist()


def flow_arrows(stats: Analytics, poses: FramePoses, min_points: int = 10) -> list[dict]:
    """One arrow per density cell with enough points: from the cell's centre along its mean velocity,
    the fastest cell's arrow 0.9 cells long."""
    grid = stats.density
    speed = np.hypot(grid.flow_east_mps, grid.flow_north_mps)
    keep = (grid.count >= min_points) & np.isfinite(speed) & (speed > 0.05)
    if not keep.any():
        return []
    rows, cols = np.nonzero(keep)
    centre = np.column_stack([grid.east0_m + (cols + 0.5) * grid.cell_m, grid.north0_m + (rows + 0.5) * grid.cell_m])
    scale = 0.9 * grid.cell_m / speed[keep].max()
    tip = centre + scale * np.column_stack([grid.flow_east_mps[keep], grid.flow_north_mps[keep]])
    start, end = lon_lat(centre, poses), lon_lat(tip, poses)
    return [{"from": a, "to": b, "speed_mps": round(float(v), 3)}
            for a, b, v in zip(np.round(start, 7).tolist(), np.round(end, 7).tolist(), speed[keep], strict=True)]


def report_data(geo: Georeferenced, stats: Analytics, options: GeoOptions, video_name: str | None,
                title: str) -> dict:
    """The data the report page embeds (its schema is ``crowdtrack.viz.report``'s)."""
    from crowdtrack.geo.georef import footprints
    from crowdtrack.viz.report import raster_layer

    poses, tracks = geo.poses, geo.tracks
    lat, lon = poses.lat_lon()
    every = max(1, round(REPORT_FOOTPRINT_EVERY_S * poses.fps))
    rings = lon_lat(footprints(poses)[::every], poses)
    grid = stats.density
    observed = np.isfinite(grid.density)
    hist = stats.histogram
    edges = np.where(np.isfinite(hist.edges), hist.edges, hist.edges[-2] + (hist.edges[-2] - hist.edges[-3]))
    return {
        "meta": {"title": title, "fps": poses.fps, "num_frames": len(poses), "width": poses.intr.width,
                 "height": poses.intr.height, "start_utc": geo.start_utc.isoformat().replace("+00:00", "Z")
                 if geo.start_utc else None, "origin": {"lat": poses.origin_lat, "lon": poses.origin_lon},
                 "assumed": list(geo.assumed), "tile_url": options.tile_url, "tile_attribution": None,
                 "video": video_name, "unique_count": int(stats.counts.unique),
                 "raster": raster_layer(options.raster, options.raster_bounds)
                 if options.raster is not None and options.raster_bounds is not None else None},
        "drone": {"lon": _round(lon, 7), "lat": _round(lat, 7), "alt_m": _round(poses.alt_m, 2),
                  "heading_deg": _round(poses.heading_deg, 2)},
        "footprints": {"frames": list(range(1, len(poses) + 1, every)),
                       "rings": [np.round(np.vstack([r, r[:1]]), 7).tolist() for r in rings]},
        "points": {"frame": tracks.frame.tolist(), "track": tracks.track_id.tolist(), "lon": _round(tracks.lon, 7),
                   "lat": _round(tracks.lat, 7), "speed_mps": _round(stats.speeds.speed_mps, 2)},
        "counts": {"per_frame": stats.counts.per_frame.tolist()},
        "density": {"cell_m": grid.cell_m, "max": float(np.nanmax(grid.density)) if observed.any() else 0.0,
                    "cells": [{"ring": np.round(r, 7).tolist(), "persons_per_m2": round(float(d), 4),
                               "observed_s": round(float(s), 2)}
                              for r, d, s in zip(grid.rings(observed), grid.density[observed],
                                                 grid.observed_s[observed], strict=True)]},
        "flow": flow_arrows(stats, poses),
        "lines": [{"name": ln.name, "coords": np.round(lon_lat(np.stack([ln.a_m, ln.b_m]), poses), 7).tolist(),
                   "in": ln.in_total, "out": ln.out_total, "observed_fraction": round(ln.observed_fraction, 4),
                   "bin_s": ln.bin_s, "bins": {"start_s": (np.arange(len(ln.bin_in)) * ln.bin_s).tolist(),
                                               "in": ln.bin_in.tolist(), "out": ln.bin_out.tolist()}}
                  for ln in stats.lines],
        "zones": [{"name": z.name, "ring": np.round(lon_lat(z.polygon_m, poses), 7).tolist(),
                   "unique_visitors": z.unique_visitors, "mean_dwell_s": _finite(z.mean_dwell_s),
                   "occupancy": z.occupancy.tolist()} for z in stats.zones],
        "speed_hist": {"edges": _round(edges, 3), "counts": hist.counts.tolist()},
    }


def geo_report(tracks_path: Path, telemetry_path: Path, out_dir: Path, *, camera: Path | None, facts: VideoFacts,
               options: GeoOptions = GeoOptions(), lines: Path | None = None, video: Path | None = None,
               report: bool = True, title: str | None = None) -> dict:
    """Geo-reference ``tracks_path`` and write the GeoJSON/CSV files, ``geo_summary.json`` and (with
    ``report``) ``report.html`` into ``out_dir``; returns the summary."""
    import time

    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    geo = georeference_files(tracks_path, telemetry_path, camera, facts, options)
    t1 = time.perf_counter()
    stats = analyse(geo, options, lines)
    t2 = time.perf_counter()
    files = write_files(geo, stats, out_dir, options)
    t3 = time.perf_counter()
    if report:
        from crowdtrack.viz.report import write_report

        name = title or f"crowdtrack: {tracks_path.parent.name}/{tracks_path.name}"
        write_report(out_dir, report_data(geo, stats, options, "video.mp4" if video else None, name), video,
                     title=name)
        files.append("report.html")
    summary = geo_summary(geo, stats, options, files, telemetry_path,
                          {"georeference": t1 - t0, "analytics": t2 - t1, "files": t3 - t2,
                           "report": time.perf_counter() - t3})
    (out_dir / "geo_summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary


def geo_summary(geo: Georeferenced, stats: Analytics, options: GeoOptions, files: list[str], telemetry_path: Path,
                seconds: dict[str, float]) -> dict:
    """``geo_summary.json``: counts, the lines and zones, what was assumed, the settings and timings."""
    return {
        "telemetry": str(telemetry_path), "telemetry_dialect": geo.telemetry_dialect, "assumed": list(geo.assumed),
        "origin": {"lat": geo.poses.origin_lat, "lon": geo.poses.origin_lon},
        "start_utc": geo.start_utc.isoformat() if geo.start_utc else None,
        "points": len(geo.tracks), "unique_count": int(stats.counts.unique), "peak_count": int(stats.counts.peak),
        "count_per_frame": stats.counts.per_frame.tolist(),
        "lines": [{"name": ln.name, "in": ln.in_total, "out": ln.out_total, "net": ln.net,
                   "observed_fraction": ln.observed_fraction, "bin_s": ln.bin_s, "bin_in": ln.bin_in.tolist(),
                   "bin_out": ln.bin_out.tolist(), "bin_observed": _round(ln.bin_observed, 4)}
                  for ln in stats.lines],
        "zones": [{"name": z.name, "unique_visitors": z.unique_visitors, "mean_dwell_s": _finite(z.mean_dwell_s),
                   "peak_occupancy": int(z.occupancy.max(initial=0)), "observed_fraction": z.observed_fraction}
                  for z in stats.zones],
        "density_max_persons_per_m2": _finite(float(np.nanmax(stats.density.density)))
        if np.isfinite(stats.density.density).any() else None,
        "speed_mps": {"median": _finite(float(np.nanmedian(stats.speeds.speed_mps)))
                      if np.isfinite(stats.speeds.speed_mps).any() else None,
                      "histogram_edges": _round(stats.histogram.edges, 3),
                      "histogram_points": stats.histogram.counts.tolist()},
        "files": files, "options": options_dict(options), "seconds": {k: round(v, 3) for k, v in seconds.items()},
    }


def telemetry_altitudes(path: Path, num_frames: int, fps: float, options: GeoOptions = GeoOptions()) -> np.ndarray:
    """(F,) altitude of every frame from any telemetry format, for the tracker's altitude-aware parts.

    A live stream (``num_frames`` 0) gets as many frames as the log covers. The heading does not
    matter here, so a file without one is not refused for it.
    """
    from crowdtrack.io.telemetry import align, read_telemetry

    tel = read_telemetry(path, options.telemetry_format)
    if num_frames <= 0:
        num_frames = int(np.floor((tel.time_s[-1] - options.offset_s) * fps)) + 1
    heading = options.heading_deg if options.heading_deg is not None or tel.heading_deg is not None else 0.0
    return align(tel, num_frames, fps, offset_s=options.offset_s, heading_deg=heading,
                 pitch_deg=options.pitch_deg, roll_deg=options.roll_deg).alt_m


def find_camera(source: str) -> Path | None:
    """``camera.json`` in or beside a video or frames folder (where ``crowdtrack sim`` puts it)."""
    path = Path(source)
    for candidate in (path / "camera.json", path.parent / "camera.json"):
        if candidate.is_file():
            return candidate
    return None
