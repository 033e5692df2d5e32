"""From tracks in pixels to the map: the files of ``crowdtrack geo`` and the report page.

Joins the pieces: the tracks (MOT), the drone's telemetry aligned to the video's frames, the
camera, the batched ray-ground intersection, the analytics, the GeoJSON/CSV exports and the
offline HTML report. ``crowdtrack track --telemetry`` calls it after tracking; ``crowdtrack geo``
calls it on tracks made before.

What the video itself does not say is looked up in this order: the options, the
``summary.json`` that ``crowdtrack track`` writes beside ``tracks.txt`` (the source's fps and
frame size), then a ``seqinfo.ini`` beside the telemetry (MOT and ``crowdtrack sim`` folders).
Every value the telemetry and the camera file did not give (heading, pitch, roll, field of view,
start time) is listed as assumed in ``geo_summary.json``, the GeoJSON files and the report; the
settings that are choices rather than guesses (the points' height, the GPS smoothing) are in
``geo_summary.json``'s options.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from crowdtrack.errors import MAX_FRAMES, ConfigError, InputError, check_frames, check_range
from crowdtrack.geo.analysis import Analytics
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.geojson import finite, rounded
from crowdtrack.geo.georef import Georeferenced, footprints, ground_tracks, lon_lat, nearest_m, poses_from_telemetry
from crowdtrack.io.camera_file import CameraFile, read_camera
from crowdtrack.io.outputs import write_json
from crowdtrack.io.telemetry.model import MAX_HEADING_DEG
from crowdtrack.io.zones import LinesAndZones

#: The finest density grid, m: a tenth of a person's width, finer than any position the map knows.
MIN_CELL_M = 0.05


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
        check_range(self.offset_s, "--telemetry-offset")
        check_range(self.heading_deg, "--heading", -MAX_HEADING_DEG, MAX_HEADING_DEG)  # ten turns: a typo beyond
        check_tile_url(self.tile_url)
        check_range(self.pitch_deg, "--pitch", -180.0, 0.0, low_open=True, high_open=True)  # below the horizon
        check_range(self.roll_deg, "--roll", -90.0, 90.0, low_open=True, high_open=True)
        check_range(self.hfov_deg, "--hfov", 0.0, 180.0, low_open=True, high_open=True)
        check_range(self.footprint_every_s, "footprint_every_s", 0.0, 1e6, low_open=True)
        check_range(self.cell_m, "--cell", MIN_CELL_M, 1e4)
        check_range(self.bin_s, "--bin", 0.0, 1e7, low_open=True)
        if self.min_frames < 1:
            raise ConfigError("min_frames", f"must be >= 1, got {self.min_frames}")
        if self.raster_bounds is not None:
            south, west, north, east = self.raster_bounds
            if not all(math.isfinite(v) for v in self.raster_bounds) or not (
                    -90 <= south < north <= 90 and -180 <= west < east <= 180):
                given = ",".join(f"{v:g}" for v in self.raster_bounds)
                raise ConfigError("--raster-bounds", f"must be SOUTH,WEST,NORTH,EAST in degrees with south < north "
                                                     f"and west < east, got {given}")


#: The placeholders a map tile URL template must hold (the Leaflet/OpenStreetMap ``{z}/{x}/{y}`` form).
TILE_PLACEHOLDERS = ("{z}", "{x}", "{y}")


def check_tile_url(url: str | None, option: str = "--tile-url") -> str | None:
    """Refuse a tile URL template that the report's map could not fetch tiles with (None: not given): it
    must be http(s) and hold ``{z}``, ``{x}`` and ``{y}``, else the page shows an empty map.

    >>> check_tile_url("https://tile.openstreetmap.org/{z}/{x}/{y}.png")
    'https://tile.openstreetmap.org/{z}/{x}/{y}.png'
    >>> check_tile_url("not a url {z}")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --tile-url: must be an http:// or https:// URL template with {z}, {x} and {y} \
(like https://tile.openstreetmap.org/{z}/{x}/{y}.png), got 'not a url {z}'
    """
    if url is None:
        return None
    ok = url.lower().startswith(("http://", "https://")) and not any(c.isspace() for c in url) and all(
        p in url for p in TILE_PLACEHOLDERS)
    if not ok:
        raise ConfigError(option, "must be an http:// or https:// URL template with {z}, {x} and {y} (like "
                                  f"https://tile.openstreetmap.org/{{z}}/{{x}}/{{y}}.png), got {url!r}")
    return url


@dataclass(frozen=True, slots=True)
class VideoFacts:
    """What the geo-referencing needs to know of the video: frames, rate and image size.

    ``frames_from`` names where ``num_frames`` came from (an option, a ``summary.json``), for the error
    when the tracks run past it; empty for a ``seqinfo.ini`` beside the telemetry, which describes the
    telemetry's sequence rather than these tracks' video (tracks past it are refused by the telemetry's
    own length check, naming the telemetry).
    """

    num_frames: int
    fps: float
    width: int | None = None
    height: int | None = None
    frames_from: str = "--frames"


def video_facts(tracks_path: Path, telemetry_path: Path, *, num_frames: int | None = None, fps: float | None = None,
                frame_size: tuple[int, int] | None = None) -> VideoFacts:
    """The video's frame count, fps and size from the options, ``summary.json`` or ``seqinfo.ini``.

    Raises:
        InputError: when no source gives the frame rate, or a ``seqinfo.ini`` beside the
            telemetry is unreadable.
    """
    from crowdtrack.io.sequences import read_seqinfo

    check_range(fps, "--fps", 0.0, 10_000.0, low_open=True)
    check_frames(num_frames, "--frames")
    summary_path = tracks_path.parent / "summary.json"
    summary = _read_json(summary_path, need_fps=fps is None, need_frames=num_frames is None)
    seqinfo = telemetry_path.parent / "seqinfo.ini"
    info = read_seqinfo(seqinfo) if seqinfo.is_file() else None
    fps = fps or summary.get("source_fps") or (info.frame_rate if info else None)
    if not fps:
        raise InputError(tracks_path, "the video's frame rate is unknown: give --fps (no summary.json or "
                                      "seqinfo.ini beside the files)")
    size = frame_size or summary.get("frame_size") or (
        (info.width, info.height) if info and info.width and info.height else None)
    frames, frames_from = next(((n, where) for n, where in ((num_frames, "--frames"),
                                                            (summary.get("frames"), str(summary_path)),
                                                            (info.length if info else None, "")) if n),
                               (0, "--frames"))
    return VideoFacts(int(frames), float(fps), *(size if size else (None, None)), frames_from=frames_from)


def _read_json(path: Path, *, need_fps: bool = True, need_frames: bool = True) -> dict:
    """A ``summary.json`` as a dict; an unreadable one is as good as none (it only fills defaults), but a
    ``frames`` or ``source_fps`` that is there and would be used must be a number that can be right.

    Raises:
        InputError: naming the file, a ``frames`` that is not a whole number from 0 (none complete yet)
            to :data:`MAX_FRAMES`, or a ``source_fps`` that is not a positive number (of those the
            options do not give).
    """
    from crowdtrack.config import parse_json, read_text, shown

    if not path.is_file():
        return {}
    try:
        doc = parse_json(read_text(path, "summary.json"), path)
    except InputError:
        return {}
    if not isinstance(doc, dict):
        return {}
    size = doc.get("frame_size")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and 0 < v <= 100_000 for v in size)):
        doc.pop("frame_size", None)
    frames = doc.get("frames")
    if need_frames and frames is not None and not (
            isinstance(frames, int) and not isinstance(frames, bool) and 0 <= frames <= MAX_FRAMES):
        raise InputError(path, f"frames must be a whole number from 0 to {MAX_FRAMES:,}, got {shown(frames)} (or "
                               "give --frames)")
    fps = doc.get("source_fps")
    if need_fps and fps not in (None, 0) and _number(fps) is None:  # 0, None: a stream's rate not yet known
        raise InputError(path, f"source_fps must be a positive number, got {shown(fps)} (or give --fps)")
    return doc


def _number(value: object) -> float | None:
    """A positive finite number from a JSON value, else None."""
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return float(value)
    return None


def camera_for(camera_path: Path | None, facts: VideoFacts, hfov_deg: float | None) -> CameraFile:
    """The camera file's intrinsics (and origin, for sim clips), or a field of view on the video's size.

    Raises:
        InputError: a camera file for another image size than the video's (when that is known).
        ConfigError: both a camera file and ``hfov_deg``, or neither (or no frame size for it).
    """
    if camera_path is not None:
        if hfov_deg is not None:
            raise ConfigError("--hfov", f"the camera file {camera_path} gives the field of view; give --camera or "
                                        "--hfov, not both")
        cam = read_camera(camera_path)
        size = (cam.intr.width, cam.intr.height)
        if facts.width and facts.height and size != (facts.width, facts.height):
            raise InputError(camera_path, f"describes {size[0]} x {size[1]} images, but the video is {facts.width} x "
                                          f"{facts.height}: give this video's camera file (or --hfov)")
        return cam
    if facts.width is None or facts.height is None:
        raise ConfigError("--camera", "give a camera file (or --hfov with a summary.json that knows the frame size)")
    if hfov_deg is None:
        raise ConfigError("--camera", "give a camera file or the horizontal field of view (--hfov)")
    return CameraFile(Intrinsics.from_hfov(facts.width, facts.height, hfov_deg))


def georeference_files(tracks_path: Path, telemetry_path: Path, camera_path: Path | None, facts: VideoFacts,
                       options: GeoOptions) -> Georeferenced:
    """Read the tracks, the telemetry and the camera, align them and put every point on the ground.

    Raises:
        InputError: besides the readers' own errors, a camera that is not above the points' plane
            in some frame (naming the telemetry file and the frame).
    """
    from crowdtrack.io.mot import read_mot
    from crowdtrack.io.telemetry import read_telemetry

    table = read_mot(tracks_path, what="tracks")
    cam = camera_for(camera_path, facts, options.hfov_deg)
    origin = (cam.origin_lat, cam.origin_lon) if cam.origin_lat is not None and cam.origin_lon is not None else None
    tel = read_telemetry(telemetry_path, options.telemetry_format)
    last = int(table.frame.max()) if len(table) else 0
    if facts.num_frames and facts.frames_from and last > facts.num_frames:
        where = facts.frames_from
        raise (ConfigError(where, f"the video has {facts.num_frames} frames, but the tracks in {tracks_path} run to "
                                  f"frame {last}") if where.startswith("--") else
               InputError(where, f"says {facts.num_frames} frames, but the tracks in {tracks_path} run to frame "
                                 f"{last}: give --frames"))
    num_frames = max(facts.num_frames, last)
    if num_frames == 0:
        raise InputError(tracks_path, "no frames: the tracks are empty and the frame count is unknown (--frames)")
    frames = aligned_poses(tel, num_frames, facts.fps, options)
    check_near_flight(cam, camera_path, None, None, tel.lat, tel.lon)
    height = cam.head_height_m if options.head_height_m is None else options.head_height_m
    low = np.flatnonzero(frames.alt_m <= height)
    if len(low):
        raise InputError(telemetry_path, f"the camera is {frames.alt_m[low[0]]:.2f} m up at frame {low[0] + 1}, not "
                                         f"above the points' height of {height} m")
    poses = poses_from_telemetry(frames, cam.intr, facts.fps, origin)
    ground = ground_tracks(table.frame, table.id, table.xy, table.conf, poses, height)
    start = options.start_utc or frames.start_utc
    assumed = (*frames.assumed, *(("hfov_deg",) if camera_path is None else ()))
    if options.start_utc is not None:
        assumed = tuple(a for a in assumed if a != "start_utc")
    elif tel.dialect.startswith("dji-srt") and frames.start_utc is not None:
        assumed = (*assumed, "start_utc_zone")  # DJI subtitles give the phone's local time, read as UTC
    rings = lon_lat(footprints(poses), poses.origin_lat, poses.origin_lon)
    return Georeferenced(ground, poses, start, assumed, tel.dialect, rings)


#: Farther than any drone camera sees, m (at 500 m up and 10 degrees below the horizon the view reaches
#: 3 km): a camera file's origin, or a counting line or zone, this far from every telemetry position
#: describes another place (a copied camera.json, a [lat, lon] swap, a typo), not this flight.
MAX_DISTANCE_FROM_FLIGHT_M = 50_000.0


def check_origin(cam: CameraFile, camera_path: Path, lat: np.ndarray, lon: np.ndarray) -> None:
    """Refuse a camera file whose ``origin`` (the ENU origin the map is drawn around) is farther than
    :data:`MAX_DISTANCE_FROM_FLIGHT_M` from every position of the telemetry (``lat``, ``lon``)."""
    if cam.origin_lat is None or cam.origin_lon is None:
        return
    far = nearest_m(cam.origin_lat, cam.origin_lon, lat, lon)
    if far > MAX_DISTANCE_FROM_FLIGHT_M:
        raise InputError(camera_path, f"origin ({cam.origin_lat:g}, {cam.origin_lon:g}) is {far / 1000:,.0f} km from "
                                      f"the nearest telemetry position (the flight starts at {lat[0]:.5f}, "
                                      f"{lon[0]:.5f}): this camera file is another flight's (remove its origin, or "
                                      "give this flight's camera file)")


def check_shapes_near(shapes: LinesAndZones, lines_path: Path, lat: np.ndarray, lon: np.ndarray) -> None:
    """Refuse a counting line or zone none of whose points lies within :data:`MAX_DISTANCE_FROM_FLIGHT_M`
    of the drone's positions (``lat``, ``lon``): it could never be seen, and it usually is a [lat, lon]
    pair written as [lon, lat] (which this says when the swapped points would be near)."""
    for kind, items in (("line", shapes.lines), ("zone", shapes.zones)):
        for item in items:
            points = (item.a, item.b) if kind == "line" else item.points  # type: ignore[attr-defined]
            far = min(nearest_m(p_lat, p_lon, lat, lon) for p_lat, p_lon in points)
            if far <= MAX_DISTANCE_FROM_FLIGHT_M:
                continue
            swapped = all(abs(p_lon) <= 90 for _, p_lon in points) and min(
                nearest_m(p_lon, p_lat, lat, lon) for p_lat, p_lon in points) <= MAX_DISTANCE_FROM_FLIGHT_M
            hint = (" Its coordinates look swapped: YAML takes [lat, lon] pairs, GeoJSON [lon, lat]." if swapped
                    else " Is it another place's file?")
            raise InputError(lines_path, f"{kind} {item.name!r} is {far / 1000:,.0f} km from the flight (more "
                                         f"than {MAX_DISTANCE_FROM_FLIGHT_M / 1000:g} km).{hint}")


def check_near_flight(cam: CameraFile, camera_path: Path | None, shapes: LinesAndZones | None,
                      lines_path: Path | None, lat: np.ndarray, lon: np.ndarray) -> None:
    """Refuse a camera origin (:func:`check_origin`) or lines and zones (:func:`check_shapes_near`)
    far from the drone's positions ``lat``, ``lon``: the checks a run makes of the flight's
    surroundings before its first frame, whatever its source (each is skipped when not given)."""
    if camera_path is not None:
        check_origin(cam, camera_path, lat, lon)
    if shapes is not None and lines_path is not None:
        check_shapes_near(shapes, lines_path, lat, lon)


def aligned_poses(tel: object, num_frames: int, fps: float, options: GeoOptions) -> object:
    """The telemetry aligned to ``num_frames`` frames at ``fps`` with the options' offset and angles
    (``align``), refused where it jumps faster than a drone flies (``check_flight_speed``): every
    reader of the flight for the map aligns it this way."""
    from crowdtrack.io.telemetry import align, check_flight_speed

    frames = align(tel, num_frames, fps, offset_s=options.offset_s, heading_deg=options.heading_deg,  # type: ignore
                   pitch_deg=options.pitch_deg, roll_deg=options.roll_deg)
    check_flight_speed(tel, num_frames, fps, options.offset_s)  # type: ignore[arg-type]
    return frames


def options_dict(options: GeoOptions) -> dict:
    """The options as JSON-able values, for ``geo_summary.json``."""
    doc = asdict(options)
    doc["start_utc"] = options.start_utc.isoformat() if options.start_utc else None
    doc["raster"] = str(options.raster) if options.raster else None
    return doc


def analyse(geo: Georeferenced, options: GeoOptions, shapes: LinesAndZones | None) -> Analytics:
    """Counts, speeds, density and flow, and the counting lines and zones of ``shapes``."""
    from crowdtrack.geo.analysis import analyse as analyse_ground

    return analyse_ground(geo, shapes.lines if shapes else (), shapes.zones if shapes else (), cell_m=options.cell_m,
                          bin_s=options.bin_s, min_frames=options.min_frames)


def write_files(geo: Georeferenced, stats: Analytics, out_dir: Path, options: GeoOptions) -> list[str]:
    """The GeoJSON and CSV files; returns their names."""
    from crowdtrack.geo.geojson import density_features, line_zone_features
    from crowdtrack.io import geo_files as export

    every = max(1, round(options.footprint_every_s * geo.poses.fps))
    speed = stats.speeds.speed_mps
    about = {"assumed": list(geo.assumed), "telemetry_dialect": geo.telemetry_dialect}
    export.write_tracks_geojson(out_dir / "tracks.geojson", geo.tracks, speed, geo.start_utc, about)
    export.write_tracks_csv(out_dir / "tracks.csv", geo.tracks, speed, geo.start_utc)
    export.write_drone_geojson(out_dir / "drone.geojson", geo.poses, geo.footprints_lonlat, every, geo.start_utc,
                               about)
    export.write_features(out_dir / "density.geojson", density_features(stats.density), about)
    names = ["tracks.geojson", "tracks.csv", "drone.geojson", "density.geojson"]
    if stats.lines or stats.zones:
        export.write_features(out_dir / "lines_zones.geojson",
                              line_zone_features(stats.lines, stats.zones, geo.poses.origin_lat,
                                                 geo.poses.origin_lon), about)
        names.append("lines_zones.geojson")
    return names


#: What ``crowdtrack geo`` writes into its folder (what ``--overwrite`` replaces, and only that).
GEO_FILES = ("tracks.geojson", "tracks.csv", "drone.geojson", "density.geojson", "lines_zones.geojson",
             "report.html", "video.mp4", "geo_summary.json")


def check_outputs(out_dir: Path, video: Path | None, options: GeoOptions, overwrite: bool = False) -> None:
    """Refuse what would fail at the end, before any work: an output folder that is a file or holds an
    earlier map (without ``overwrite``), a video or background image that is not there or not one.
    """
    from crowdtrack.io.outputs import check_owned_outputs
    from crowdtrack.io.source import open_source

    check_owned_outputs(out_dir, "--out", GEO_FILES, overwrite=overwrite)
    if video is not None:
        if not video.exists():
            raise InputError(video, "no such video file or frames folder")
        open_source(video)  # decodes the first frame: a file that is not a video is refused here
    if options.raster is not None and not options.raster.is_file():
        raise InputError(options.raster, "no such background image")


def georeference(tracks_path: str | Path, telemetry_path: str | Path, out_dir: str | Path, *,
                 camera: str | Path | None = None, facts: VideoFacts | None = None,
                 options: GeoOptions = GeoOptions(), lines: str | Path | None = None, video: str | Path | None = None,
                 report: bool = True, title: str | None = None, overwrite: bool = False) -> dict:
    """Geo-reference the tracks in ``tracks_path`` with the drone's telemetry and write the GeoJSON/CSV
    files, ``geo_summary.json`` and (with ``report``) ``report.html`` into ``out_dir``; returns the
    summary (``geo_summary.json``'s content).

    Every input is read and checked before anything is written; the files are made in a staging
    folder inside ``out_dir`` and moved into place together, ``geo_summary.json`` last, so that an
    interrupted run never leaves a report beside tracks it was not made from.

    Args:
        tracks_path: MOT tracks, e.g. the ``tracks.txt`` of ``crowdtrack track``.
        telemetry_path: the flight's telemetry, any dialect ``crowdtrack.io.telemetry`` reads.
        camera: a camera file (width, height and a field of view or focal length); without one
            ``options.hfov_deg`` and the frame size are needed.
        facts: the video's frame count, rate and size (default: from the ``summary.json`` beside the
            tracks, or a ``seqinfo.ini`` beside the telemetry).
        lines: counting lines and zones (YAML or GeoJSON, in lat/lon).
        video: the video (or frames folder) to show beside the map in the report.
        overwrite: replace the map files of an earlier run in ``out_dir`` (other files are kept).
    """
    import time

    from crowdtrack.io.outputs import STAGING, make_output_folder, publish_staged, remove_owned
    from crowdtrack.io.zones import read_lines_and_zones

    tracks_path, telemetry_path, out_dir = Path(tracks_path), Path(telemetry_path), Path(out_dir)
    camera = Path(camera) if camera is not None else None
    lines = Path(lines) if lines is not None else None
    video = Path(video) if video is not None else None
    facts = facts or video_facts(tracks_path, telemetry_path)
    check_outputs(out_dir, video if report else None, options, overwrite)
    shapes = read_lines_and_zones(lines) if lines is not None else None
    raster = None
    if report and options.raster is not None and options.raster_bounds is not None:
        from crowdtrack.viz.report import raster_layer

        raster = raster_layer(options.raster, options.raster_bounds)
    t0 = time.perf_counter()
    geo = georeference_files(tracks_path, telemetry_path, camera, facts, options)
    if shapes is not None and lines is not None:
        lat, lon = geo.poses.lat_lon()
        check_shapes_near(shapes, lines, lat, lon)
    t1 = time.perf_counter()
    stats = analyse(geo, options, shapes)
    t2 = time.perf_counter()
    make_output_folder(out_dir)
    remove_owned(out_dir, GEO_FILES)
    staging = make_output_folder(out_dir / STAGING)
    files = write_files(geo, stats, staging, options)
    t3 = time.perf_counter()
    if report:
        from crowdtrack.viz.report import write_report
        from crowdtrack.viz.report_data import report_data

        name = title or f"crowdtrack: {tracks_path.parent.name}/{tracks_path.name}"
        data = report_data(geo, stats, title=name, video_name="video.mp4" if video else None,
                           tile_url=options.tile_url, raster=raster)
        write_report(staging, data, video, title=name)
        files.append("report.html")
    summary = geo_summary(geo, stats, options, files, telemetry_path,
                          {"georeference": t1 - t0, "analytics": t2 - t1, "files": t3 - t2,
                           "report": time.perf_counter() - t3})
    write_json(staging / "geo_summary.json", summary)
    publish_staged(out_dir, last="geo_summary.json")
    return summary


def geo_summary(geo: Georeferenced, stats: Analytics, options: GeoOptions, files: list[str], telemetry_path: Path,
                seconds: dict[str, float]) -> dict:
    """``geo_summary.json``: counts, the lines and zones, what was assumed, the settings and timings."""
    density, speed = stats.density.density, stats.speeds.speed_mps
    median_speed = finite(float(np.nanmedian(speed))) if np.isfinite(speed).any() else None
    return {
        "telemetry": str(telemetry_path), "telemetry_dialect": geo.telemetry_dialect, "assumed": list(geo.assumed),
        "origin": {"lat": geo.poses.origin_lat, "lon": geo.poses.origin_lon},
        "start_utc": geo.start_utc.isoformat() if geo.start_utc else None,
        "points": len(geo.tracks), "unique_count": int(stats.counts.unique), "peak_count": int(stats.counts.peak),
        "count_per_frame": stats.counts.per_frame.tolist(),
        "lines": [{"name": ln.name, "in": ln.in_total, "out": ln.out_total, "net": ln.net,
                   "observed_fraction": ln.observed_fraction, "bin_s": ln.bin_s, "bin_in": ln.bin_in.tolist(),
                   "bin_out": ln.bin_out.tolist(), "bin_observed": rounded(ln.bin_observed, 4)}
                  for ln in stats.lines],
        "zones": [{"name": z.name, "unique_visitors": z.unique_visitors, "mean_dwell_s": finite(z.mean_dwell_s),
                   "peak_occupancy": int(z.occupancy.max(initial=0)), "observed_fraction": z.observed_fraction}
                  for z in stats.zones],
        "density_max_persons_per_m2": finite(float(np.nanmax(density))) if np.isfinite(density).any() else None,
        "speed_mps": {"median": median_speed,
                      "histogram_edges": rounded(stats.histogram.edges, 3),
                      "histogram_points": stats.histogram.counts.tolist()},
        "warnings": plausibility_warnings(median_speed),
        "files": files, "options": options_dict(options), "seconds": {k: round(v, 3) for k, v in seconds.items()},
    }


#: People walk at about 1.4 m/s; a crowd's median ground speed above this says the map is moving
#: under them: drone GPS jitter, a time offset or a wrong heading or altitude.
PLAUSIBLE_MEDIAN_SPEED_MPS = 2.0


def plausibility_warnings(median_speed_mps: float | None) -> list[str]:
    """What in the results suggests the telemetry is off (a crowd walking implausibly fast)."""
    median = median_speed_mps or 0.0
    if median > PLAUSIBLE_MEDIAN_SPEED_MPS:
        return [f"the people's median ground speed is {median:.1f} m/s (people walk at about 1.4): the "
                "telemetry is probably jittery or out of sync (try --telemetry-offset), or the heading, "
                "altitude or field of view is wrong"]
    return []


def telemetry_altitudes(path: Path, num_frames: int, fps: float, options: GeoOptions = GeoOptions()) -> np.ndarray:
    """(F,) altitude of every frame from any telemetry format, for the tracker's altitude-aware parts.

    crowdtrack's own CSV keeps :func:`~crowdtrack.io.telemetry.read_altitudes`' rules (one row per
    frame, more rows than frames allowed, a ``frame,alt_m`` file enough), which the ablation uses
    too. Other formats are aligned by time; the heading and the gimbal's angles do not matter here, so
    a file without a heading, or with a pitch the map would refuse, is not refused for it. A live
    stream (``num_frames`` 0) gets as many frames as the log covers.
    """
    from crowdtrack.io.telemetry import align, read_altitudes, read_telemetry, sniff_file

    if options.telemetry_format in ("auto", "crowdtrack") and sniff_file(path) == "crowdtrack":
        return read_altitudes(path, num_frames or None)
    tel = read_telemetry(path, options.telemetry_format)
    if num_frames <= 0:
        num_frames = telemetry_frames(tel, fps, options.offset_s)
    heading = options.heading_deg if options.heading_deg is not None or tel.heading_deg is not None else 0.0
    # nor do the gimbal's angles: a file whose pitch cannot be mapped is refused by the map's check, not here
    pitch = options.pitch_deg if options.pitch_deg is not None else -90.0
    roll = options.roll_deg if options.roll_deg is not None else 0.0
    return align(tel, num_frames, fps, offset_s=options.offset_s, heading_deg=heading, pitch_deg=pitch,
                 roll_deg=roll).alt_m


def telemetry_frames(tel: object, fps: float, offset_s: float = 0.0) -> int:
    """The video frames a telemetry log covers, for a live stream whose length is not known: one a row
    for the one-row-per-frame formats, else up to its last sample's time."""
    from crowdtrack.io.telemetry import ONE_ROW_PER_FRAME

    if tel.dialect in ONE_ROW_PER_FRAME:  # type: ignore[attr-defined]
        return len(tel)  # type: ignore[arg-type]
    return int(np.floor((tel.time_s[-1] - offset_s) * fps + 1e-6)) + 1  # type: ignore[attr-defined]


def telemetry_has_heading(path: Path, options: GeoOptions) -> bool:
    """Whether the map step will know the camera's heading: from the file or from ``--heading``."""
    from crowdtrack.io.telemetry import read_telemetry

    return options.heading_deg is not None or read_telemetry(path, options.telemetry_format).heading_deg is not None


def find_camera(source: str) -> Path | None:
    """``camera.json`` in or beside a video or frames folder (where ``crowdtrack sim`` puts it).

    Raises:
        InputError: a ``camera.json`` there that is a folder or a dangling link.
    """
    path = Path(source)
    for candidate in (path / "camera.json", path.parent / "camera.json"):
        if candidate.is_file():
            return candidate
        if candidate.is_dir() or candidate.is_symlink():  # not silently skipped: the user put it there
            what = "a folder" if candidate.is_dir() else "a link to nothing"
            raise InputError(candidate, f"is {what}, not a camera file: make it the camera's JSON, or remove it "
                                        "(and give --camera or --hfov)")
    return None
