"""``crowdtrack geo``: tracks in pixels onto the map, with analytics and the offline report page."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.errors import ConfigError


def parse_utc(text: str | None) -> datetime | None:
    """``2026-05-01T12:00:00Z`` (or with an offset) -> an aware UTC datetime; no zone means UTC."""
    if text is None:
        return None
    try:
        stamp = datetime.fromisoformat(text.replace("Z", "+00:00"))
        return stamp.replace(tzinfo=UTC) if stamp.tzinfo is None else stamp.astimezone(UTC)
    except (ValueError, OverflowError):  # not a time; a time zone that takes it out of years 1-9999
        raise ConfigError("--start-utc", f"expected an ISO 8601 time like 2026-05-01T12:00:00Z, got {text!r}") from None


def parse_bounds(text: str | None) -> tuple[float, float, float, float] | None:
    """``S,W,N,E`` in degrees -> a tuple of four floats."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4:
        raise ConfigError("--raster-bounds", f"expected SOUTH,WEST,NORTH,EAST in degrees, got {text!r}")
    return values  # type: ignore[return-value]


def geo_options(telemetry_format: str = "auto", telemetry_offset: float = 0.0, heading: float | None = None,
                pitch: float | None = None, roll: float | None = None, hfov: float | None = None,
                start_utc: str | None = None, cell: float = 2.0, bin_s: float = 10.0, tile_url: str | None = None,
                raster: Path | None = None, raster_bounds: str | None = None, head_height: float | None = None):
    """The :class:`crowdtrack.jobs.georeference.GeoOptions` of the command-line options."""
    from crowdtrack.jobs.georeference import GeoOptions

    return GeoOptions(telemetry_format=telemetry_format, offset_s=telemetry_offset, heading_deg=heading,
                      pitch_deg=pitch, roll_deg=roll, hfov_deg=hfov, start_utc=parse_utc(start_utc), cell_m=cell,
                      bin_s=bin_s, tile_url=tile_url, raster=raster, raster_bounds=parse_bounds(raster_bounds),
                      head_height_m=head_height)


def geo_command(
    tracks: Annotated[Path, typer.Argument(help="Tracks (MOT), e.g. the tracks.txt of crowdtrack track.")],
    telemetry: Annotated[Path, typer.Option(help="Flight telemetry: crowdtrack CSV, UP-COUNT-TRACK GPS txt, DJI "
                                                 ".SRT, or an AirData/FlightReader CSV.")],
    out: Annotated[Path, typer.Option(help="Output folder (GeoJSON, CSV, geo_summary.json, report.html).")],
    camera: Annotated[Path | None, typer.Option(help="Camera JSON (width, height and hfov_deg, fx or focal_mm); "
                                                     "crowdtrack sim writes camera.json.")] = None,
    telemetry_format: Annotated[str, typer.Option(help="auto, crowdtrack, upcount, srt, airdata, flightreader.")
                                ] = "auto",
    telemetry_offset: Annotated[float, typer.Option(help="Telemetry time of the first frame, s (a manual sync).")
                                ] = 0.0,
    heading: Annotated[float | None, typer.Option(help="Camera heading, degrees from north, where the telemetry "
                                                       "has none (or to override it).")] = None,
    pitch: Annotated[float | None, typer.Option(help="Gimbal pitch, degrees (-90 nadir); default the file's, "
                                                     "else -90.")] = None,
    roll: Annotated[float | None, typer.Option(help="Camera roll, degrees; default the file's, else 0.")] = None,
    hfov: Annotated[float | None, typer.Option(help="Horizontal field of view, degrees, without --camera.")] = None,
    fps: Annotated[float | None, typer.Option(help="Video frame rate (default: summary.json or seqinfo.ini).")
                   ] = None,
    frames: Annotated[int | None, typer.Option(help="Frames of the video (default: summary.json, seqinfo.ini or "
                                                    "the tracks).")] = None,
    start_utc: Annotated[str | None, typer.Option(help="UTC time of the first frame, ISO 8601, where the "
                                                       "telemetry gives none.")] = None,
    lines: Annotated[Path | None, typer.Option(help="Counting lines and zones in lat/lon (YAML or GeoJSON).")
                     ] = None,
    video: Annotated[Path | None, typer.Option(help="The video (or frames folder) to show beside the map.")] = None,
    cell: Annotated[float, typer.Option(help="Density grid cell, m (0.05 to 10,000).")] = 2.0,
    bin_s: Annotated[float, typer.Option("--bin", help="Time bin of the counting lines, s.")] = 10.0,
    tile_url: Annotated[str | None, typer.Option(help="Map tile URL template for the report (default: none, "
                                                      "an offline metre grid).")] = None,
    raster: Annotated[Path | None, typer.Option(help="A north-up PNG/JPEG of the ground for the report's "
                                                     "background (embedded; with --raster-bounds).")] = None,
    raster_bounds: Annotated[str | None, typer.Option(help="SOUTH,WEST,NORTH,EAST of --raster, degrees.")] = None,
    head_height: Annotated[float | None, typer.Option(help="Height of the tracked points above the ground, m "
                                                           "(default 1.7: heads; 0 for feet).")] = None,
    no_report: Annotated[bool, typer.Option("--no-report", help="Only the files, no report.html.")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the map files of an earlier run in --out "
                                                                "(other files there are kept).")] = False,
) -> None:
    """Map tracks onto the ground with the drone's telemetry: GeoJSON, CSV, analytics and report.html."""
    from crowdtrack.jobs.georeference import georeference, video_facts

    options = geo_options(telemetry_format, telemetry_offset, heading, pitch, roll, hfov, start_utc, cell, bin_s,
                          tile_url, raster, raster_bounds, head_height)
    facts = video_facts(tracks, telemetry, num_frames=frames, fps=fps)
    summary = georeference(tracks, telemetry, out, camera=camera, facts=facts, options=options, lines=lines,
                         video=video, report=not no_report, overwrite=overwrite)
    echo_geo_summary(summary, out)


def echo_geo_summary(summary: dict, out: Path) -> None:
    """One line on what was written, and a warning line for every assumed value."""
    typer.echo(f"{summary['points']} points of {summary['unique_count']} tracks on the map; wrote "
               f"{', '.join(summary['files'])} in {out}")
    if summary["assumed"]:
        typer.echo(f"assumed (not in the telemetry): {', '.join(summary['assumed'])}", err=True)
    for warning in summary["warnings"]:
        typer.echo(f"warning: {warning}", err=True)
