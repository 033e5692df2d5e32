"""``crowdtrack track`` and ``crowdtrack demo``: the online system on a video, frames folder or stream,
then (with telemetry and a known camera) the tracks on the map."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from crowdtrack.cli.app import _fail, app
from crowdtrack.errors import ConfigError, CrowdtrackError, InputError

if TYPE_CHECKING:
    from crowdtrack.georeport import GeoOptions


def _pipeline_settings(tracker: str, altitude: float | None, no_cmc: bool, no_alt: bool, no_cls: bool,
                       no_ddcf: bool, video: bool, settings: list[str] | None) -> object:
    from dataclasses import replace

    from crowdtrack.pipeline import Settings
    from crowdtrack.track.config import parse_settings, with_overrides
    from crowdtrack.track.config import preset as tracker_preset

    config = with_overrides(tracker_preset(tracker), **parse_settings(settings or []))
    config = replace(config, classify=not no_cls, ddcf=not no_ddcf,
                     altitude_gating=config.altitude_gating and not no_alt)
    return Settings(tracker=config, cmc=not no_cmc, altitude_m=altitude, video=video)


#: Altitude assumed without telemetry, per dataset kind: DroneCrowd's emulated 100 m, UP-COUNT-TRACK's mid 60 m.
DATASET_ALTITUDE_M = {"dronecrowd": 100.0, "upcount": 60.0}


@app.command("track")
def track_command(
    source: Annotated[str, typer.Argument(help="Video file (MP4, MOV, AVI, MKV), folder of numbered frames, or "
                                               "stream URL (rtsp://, udp://, ...).")],
    out: Annotated[Path, typer.Option(help="Output folder: tracks.txt, summary.json (and tracks.mp4).")],
    telemetry: Annotated[Path | None, typer.Option(help="Per-frame telemetry CSV (crowdtrack's: frame,...,alt_m,...); "
                                                        "its altitude drives the altitude-aware parts.")] = None,
    preset: Annotated[str | None, typer.Option(help="dronecrowd or upcount: the altitude to assume without "
                                                    "telemetry (100 m, 60 m).")] = None,
    altitude: Annotated[float | None, typer.Option(help="Altitude of every frame, m, without telemetry.")] = None,
    weights: Annotated[Path | None, typer.Option(help="Folder with dot-lite.pt (localiser) and/or cls.pt (crop "
                                                      "classifier); default: the shipped weights.")] = None,
    tracker: Annotated[str, typer.Option(help="Tracker preset: crowdtrack, paper, paper-alt, reference.")
                       ] = "crowdtrack",
    no_cmc: Annotated[bool, typer.Option("--no-cmc", help="No camera motion compensation.")] = False,
    no_alt: Annotated[bool, typer.Option("--no-alt", help="No altitude-aware gate.")] = False,
    no_cls: Annotated[bool, typer.Option("--no-cls", help="No crop-classifier validation.")] = False,
    no_ddcf: Annotated[bool, typer.Option("--no-ddcf", help="No correlation filters.")] = False,
    video: Annotated[bool, typer.Option("--video", help="Also write tracks.mp4 with points and trails.")] = False,
    settings: Annotated[list[str] | None, typer.Option("--set", metavar="FIELD=VALUE",
                                                       help="Change one tracker setting (repeatable).")] = None,
    camera: Annotated[Path | None, typer.Option(help="Camera JSON for the map (default: camera.json in or beside "
                                                     "SOURCE, as crowdtrack sim writes it).")] = None,
    hfov: Annotated[float | None, typer.Option(help="Horizontal field of view, degrees, without a camera file.")
                    ] = None,
    heading: Annotated[float | None, typer.Option(help="Camera heading, degrees, where the telemetry has none.")
                       ] = None,
    telemetry_offset: Annotated[float, typer.Option(help="Telemetry time of the first frame, s.")] = 0.0,
    lines: Annotated[Path | None, typer.Option(help="Counting lines and zones in lat/lon (YAML or GeoJSON).")
                     ] = None,
    no_report: Annotated[bool, typer.Option("--no-report", help="With --telemetry: the map files but no "
                                                                "report.html.")] = False,
) -> None:
    """Track and count the people of a drone video, online, with every module of the paper; with
    --telemetry, also put them on the map (crowdtrack geo's files and report.html)."""
    from crowdtrack.cli.geo import geo_options

    try:
        geo = GeoRequest(camera, geo_options(telemetry_offset=telemetry_offset, heading=heading, hfov=hfov), lines,
                         not no_report)
        summary = _run_track(source, out, telemetry, preset=preset, altitude=altitude, weights=weights,
                             tracker=tracker, no_cmc=no_cmc, no_alt=no_alt, no_cls=no_cls, no_ddcf=no_ddcf,
                             video=video, settings=settings, geo=geo)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"{summary['frames']} frames at {summary['fps']:.1f} fps, {summary['unique_count']} people counted; "
               f"wrote {out / 'tracks.txt'} and {out / 'summary.json'}"
               + (f" ({summary['dropped_frames']} frames dropped)" if summary["dropped_frames"] else ""))


def _run_track(source: str, out: Path, telemetry: Path | None, *, preset: str | None = None,
               altitude: float | None = None, weights: Path | None = None, tracker: str = "crowdtrack",
               no_cmc: bool = False, no_alt: bool = False, no_cls: bool = False, no_ddcf: bool = False,
               video: bool = False, settings: list[str] | None = None, geo: GeoRequest | None = None) -> dict:
    from rich.progress import Progress

    from crowdtrack.georeport import telemetry_altitudes
    from crowdtrack.io.source import open_source
    from crowdtrack.localise.infer import Localiser
    from crowdtrack.pipeline import run
    from crowdtrack.track.classify import load_classifier

    if preset is not None and preset not in DATASET_ALTITUDE_M:
        raise ConfigError("preset", f"unknown preset {preset!r}; choose dronecrowd or upcount")
    if altitude is None and telemetry is None and preset is not None:
        altitude = DATASET_ALTITUDE_M[preset]
    config = _pipeline_settings(tracker, altitude, no_cmc, no_alt, no_cls, no_ddcf, video, settings)
    if weights is not None and not any((weights / f).is_file() for f in ("dot-lite.pt", "cls.pt")):
        raise InputError(weights, "holds neither dot-lite.pt (localiser) nor cls.pt (crop classifier)")
    frames = open_source(source)
    geo = _with_defaults(geo)
    altitudes = telemetry_altitudes(telemetry, frames.frame_count, frames.fps, geo.options) \
        if telemetry is not None else None
    unmapped = _why_not_mapped(source, telemetry, geo) if telemetry is not None else None
    if unmapped:
        typer.echo(f"{unmapped}: the tracks will not be put on the map", err=True)
    localiser = Localiser.from_checkpoint(weights / "dot-lite.pt" if weights and (weights / "dot-lite.pt").is_file()
                                          else None)
    classifier = None
    if config.tracker.classify:
        classifier = load_classifier(weights / "cls.pt") if weights and (weights / "cls.pt").is_file() \
            else load_classifier()
    with Progress(transient=True) as bar:
        task = bar.add_task("tracking", total=frames.frame_count or None)

        def progress(frame: int, fps: float) -> None:
            bar.update(task, completed=frame, description=f"tracking, {fps:.1f} fps")

        summary = run(frames, out, config, localiser, classifier, altitudes, progress)
    if telemetry is not None and not unmapped:
        summary["geo"] = _geo_after_track(source, out, telemetry, summary, geo)
    return summary


def _with_defaults(geo: GeoRequest | None) -> GeoRequest:
    from dataclasses import replace

    from crowdtrack.georeport import GeoOptions

    geo = geo or GeoRequest()
    return geo if geo.options is not None else replace(geo, options=GeoOptions())


@dataclass(frozen=True)
class GeoRequest:
    """What ``crowdtrack track`` passes on to the geo-referencing after tracking (options: a
    ``crowdtrack.georeport.GeoOptions``, None for its defaults)."""

    camera: Path | None = None
    options: GeoOptions | None = None
    lines: Path | None = None
    report: bool = True


def _why_not_mapped(source: str, telemetry: Path, geo: GeoRequest) -> str | None:
    """Why the tracks of ``source`` cannot be put on the map, or None when they can: checked before
    tracking, so that a long run does not end in an error."""
    from crowdtrack.georeport import find_camera, telemetry_has_heading

    if geo.camera is None and find_camera(source) is None and geo.options.hfov_deg is None:
        return "no camera file (--camera) or field of view (--hfov)"
    if not telemetry_has_heading(telemetry, geo.options):
        return f"{telemetry} has no heading (--heading DEGREES)"
    return None


def _geo_after_track(source: str, out: Path, telemetry: Path, summary: dict, geo: GeoRequest) -> dict | None:
    """Map the new tracks (``crowdtrack geo``'s files and report in ``out``) when the camera is known:
    ``--camera``, a ``camera.json`` in or beside the source, or ``--hfov``."""
    from crowdtrack.georeport import VideoFacts, find_camera, geo_report

    camera = geo.camera or find_camera(source)
    w, h = summary["frame_size"] or (None, None)
    facts = VideoFacts(summary["frames"], summary["source_fps"], w, h)
    video = out / "tracks.mp4" if (out / "tracks.mp4").is_file() else Path(source) if Path(source).exists() else None
    result = geo_report(out / "tracks.txt", telemetry, out, camera=camera, facts=facts, options=geo.options,
                        lines=geo.lines, video=video, report=geo.report, title=f"crowdtrack: {summary['source']}")
    typer.echo(f"on the map: {', '.join(result['files'])} in {out}"
               + (f" (assumed: {', '.join(result['assumed'])})" if result["assumed"] else ""))
    return {"files": result["files"], "assumed": result["assumed"]}


@app.command("demo")
def demo_command(
    out: Annotated[Path, typer.Option(help="Folder for the clip and the results.")] = Path("demo-run"),
    frames: Annotated[int, typer.Option(help="Frames of the clip.")] = 100,
    seed: Annotated[int, typer.Option(help="Seed of the clip.")] = 1,
) -> None:
    """Render a short crowdtrack sim clip (a moving drone over a crowd), track it with every module, and
    score the tracks against the clip's exact ground truth (the same numbers on every run)."""
    from dataclasses import replace

    from crowdtrack.cli.report import render_eval
    from crowdtrack.io.mot import read_mot
    from crowdtrack.metrics.evaluate import combine, evaluate_sequence
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    try:
        config, base = load_preset("demo")
        config = replace(config, frames=frames)
        if (out / config.name).exists():
            shutil.rmtree(out / config.name)
        clip = simulate_clip(config, seed, out, base, images=True)
        typer.echo(f"rendered {clip / (config.name + '.mp4')} and {clip / 'img1'} ({frames} frames)")
        # tracked from the JPEG frames: x264 is not bit-exact from run to run, the JPEG encoder is
        summary = _run_track(str(clip / "img1"), out / "tracks", clip / "telemetry.csv")
        truth = read_mot(clip / "gt" / "gt.txt")
        tracks = read_mot(out / "tracks" / "tracks.txt")
        result = combine([evaluate_sequence(config.name, truth, tracks, frames)])
    except CrowdtrackError as err:
        _fail(err)
    render_eval(result)
    typer.echo(f"{summary['unique_count']} people counted ({len(set(truth.annotated().id.tolist()))} in the ground "
               f"truth), {summary['fps']:.1f} fps for the whole pipeline; results in {out / 'tracks'}")


