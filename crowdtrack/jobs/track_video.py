"""``crowdtrack track``: the online system on a video, frames folder or stream, then (with telemetry and
a known camera) the tracks on the map.

:func:`track_video` is the whole job as a library function: it checks every input and the
output folder before the first frame, loads the weights, runs the online system
(:mod:`crowdtrack.jobs._online`: localiser, camera motion compensation, the tracker with the
altitude-aware gate, the crop classifier and the correlation filters) and, when the telemetry,
the camera and the heading are known, geo-references the tracks and writes the map's files and
``report.html`` beside them (:mod:`crowdtrack.jobs.georeference`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from crowdtrack.datasets import dataset_altitude
from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.outputs import check_output_folder, make_output_folder
from crowdtrack.jobs._online import Settings, run
from crowdtrack.jobs.georeference import GeoOptions
from crowdtrack.track.config import TrackerConfig, parse_settings, with_overrides
from crowdtrack.track.config import preset as tracker_preset
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True)
class GeoRequest:
    """What the geo-referencing after tracking needs beyond the telemetry.

    Attributes:
        camera: a camera file (None: ``camera.json`` in or beside the source, or ``options.hfov_deg``).
        options: how to geo-reference and summarise.
        lines: counting lines and zones (YAML or GeoJSON), if any.
        report: also write ``report.html``.
    """

    camera: Path | None = None
    options: GeoOptions = GeoOptions()
    lines: Path | None = None
    report: bool = True


@dataclass(frozen=True, slots=True, eq=False)
class Run:
    """What a tracking run wrote: its folder, its summary (also in ``summary.json``) and what the user
    should know (inputs that were assumed or could not be used)."""

    out: Path
    summary: dict
    notes: tuple[str, ...] = ()

    @property
    def tracks_file(self) -> Path:
        """``tracks.txt``: MOT rows of the confirmed tracks, frame by frame."""
        return self.out / "tracks.txt"

    @property
    def unique_count(self) -> int:
        """People counted: tracks confirmed over the whole run."""
        return int(self.summary["unique_count"])

    @property
    def count_per_frame(self) -> list[int]:
        """People shown in each frame."""
        return list(self.summary["count_per_frame"])

    @property
    def fps(self) -> float:
        """Frames per second of the whole pipeline."""
        return float(self.summary["fps"])

    @property
    def geo(self) -> dict | None:
        """The map's files and what was assumed in making them, when the tracks were put on the map."""
        return self.summary.get("geo")

    def tracks(self) -> MotTable:
        """The tracks as a table (frame, id, box, confidence per row)."""
        from crowdtrack.io.mot import read_mot

        return read_mot(self.tracks_file, what="tracks")


def online_settings(tracker: str | TrackerConfig = "crowdtrack", overrides: Sequence[str] | Mapping[str, object] = (),
                    *, cmc: bool = True, alt: bool = True, cls: bool = True, ddcf: bool = True,
                    altitude_m: float | None = None, video: bool = False) -> Settings:
    """The online system's settings from a tracker preset (or configuration), ``--set`` style
    overrides (``["gate.radius_px=12"]`` or a mapping) and the four modules' switches."""
    config = tracker_preset(tracker) if isinstance(tracker, str) else tracker
    values = parse_settings(list(overrides)) if not isinstance(overrides, Mapping) else dict(overrides)
    config = with_overrides(config, values)
    config = config.with_modules(alt=config.gate.altitude and alt, cls=cls, ddcf=ddcf)
    return Settings(tracker=config, cmc=cmc, altitude_m=altitude_m, video=video)


def track_video(source: str | Path, out: str | Path, *, telemetry: str | Path | None = None,
                camera: str | Path | None = None, lines: str | Path | None = None, weights: str | Path | None = None,
                tracker: str | TrackerConfig = "crowdtrack", overrides: Sequence[str] | Mapping[str, object] = (),
                cmc: bool = True, alt: bool = True, cls: bool = True, ddcf: bool = True,
                altitude_m: float | None = None, dataset: str | None = None, video: bool = False,
                report: bool = True, geo_options: GeoOptions | None = None, overwrite: bool = False,
                progress: Callable[[int, float], None] | None = None,
                log: Callable[[str], None] | None = None) -> Run:
    """Track and count the people of a drone video, online; with ``telemetry``, also put them on the map.

    Args:
        source: a video file (MP4, MOV, AVI, MKV), a folder of numbered frames, or a stream URL.
        out: the run's folder (refused when it holds files, unless ``overwrite``).
        telemetry: the flight's telemetry (crowdtrack CSV, DJI .SRT, AirData/FlightReader CSV,
            UP-COUNT-TRACK GPS txt): its altitude drives the altitude-aware parts, and with a
            known camera and heading the tracks go on the map.
        camera: the camera file for the map (default: ``camera.json`` in or beside ``source``).
        lines: counting lines and zones for the map (YAML or GeoJSON, in lat/lon).
        weights: a localiser checkpoint, or a folder with ``dot-lite.pt`` (or ``best.pt``) and/or
            ``cls.pt`` (default: the shipped weights).
        tracker: a tracker preset (``crowdtrack``, ``paper``, ``paper-alt``, ``reference``) or a
            configuration; ``overrides`` change single settings of it.
        cmc, alt, cls, ddcf: the paper's four modules (camera motion compensation, the
            altitude-aware gate, the crop classifier, the correlation filters).
        altitude_m: the altitude of every frame without telemetry; ``dataset`` (``dronecrowd`` or
            ``upcount``) assumes that dataset's.
        video: also write ``tracks.mp4`` with points and trails.
        report: with the map, also write ``report.html``.
        geo_options: how to geo-reference (heading, field of view, time offset, ...).
        progress: called after every frame with its number and the frames per second so far.
        log: called with what the user should know (the notes of the returned run, as they arise).

    Raises:
        CrowdtrackError: for a bad input or option, before any frame is processed.
    """
    from crowdtrack.io.source import open_source
    from crowdtrack.io.weights import load_classifier, load_localiser
    from crowdtrack.jobs.georeference import telemetry_altitudes

    notes: list[str] = []

    def note(text: str) -> None:
        notes.append(text)
        if log is not None:
            log(text)

    out = Path(out)
    telemetry = Path(telemetry) if telemetry is not None else None
    geo = GeoRequest(Path(camera) if camera is not None else None, geo_options or GeoOptions(),
                     Path(lines) if lines is not None else None, report)
    if dataset is not None and dataset_altitude(dataset) is None:
        raise ConfigError("--preset", f"unknown dataset {dataset!r}; choose dronecrowd or upcount")
    if altitude_m is None and telemetry is None and dataset is not None:
        altitude_m = dataset_altitude(dataset)
    settings = online_settings(tracker, overrides, cmc=cmc, alt=alt, cls=cls, ddcf=ddcf, altitude_m=altitude_m,
                               video=video)
    localiser_path, classifier_path = weight_files(Path(weights) if weights is not None else None)
    check_output_folder(out, "--out", fresh=True, overwrite=overwrite)
    frames = open_source(str(source))
    altitudes = telemetry_altitudes(telemetry, frames.frame_count, frames.fps, geo.options) \
        if telemetry is not None else None
    unmapped = why_not_mapped(str(source), telemetry, geo) if telemetry is not None else None
    if unmapped:
        note(f"{unmapped}: the tracks will not be put on the map")
    localiser = load_localiser(localiser_path)
    classifier = load_classifier(classifier_path) if settings.tracker.classify else None
    make_output_folder(out, clear=overwrite)
    summary = run(frames, out, settings, localiser, classifier, altitudes, progress)
    if telemetry is not None and not unmapped:
        summary["geo"] = _map_tracks(str(source), out, telemetry, summary, geo, note)
    return Run(out, summary, tuple(notes))


def weight_files(weights: Path | None) -> tuple[Path | None, Path | None]:
    """The localiser's and the classifier's weights files of ``--weights`` (None: the shipped one).

    ``weights`` is a localiser checkpoint, or a folder with ``dot-lite.pt`` (or ``best.pt``, as
    ``crowdtrack train localiser`` names it) and/or ``cls.pt``.

    Raises:
        InputError: when ``weights`` is neither.
    """
    if weights is None:
        return None, None
    if weights.is_file():
        return weights, None
    if not weights.is_dir():
        raise InputError(weights, "no such weights file or folder (--weights)")
    localiser = next((weights / n for n in ("dot-lite.pt", "best.pt") if (weights / n).is_file()), None)
    classifier = weights / "cls.pt" if (weights / "cls.pt").is_file() else None
    if localiser is None and classifier is None:
        raise InputError(weights, "holds neither dot-lite.pt or best.pt (localiser) nor cls.pt (crop classifier)")
    return localiser, classifier


def why_not_mapped(source: str, telemetry: Path, geo: GeoRequest) -> str | None:
    """Why the tracks of ``source`` cannot be put on the map, or None when they can: checked before
    tracking, so that a long run does not end in an error."""
    from crowdtrack.jobs.georeference import find_camera, telemetry_has_heading

    if geo.camera is None and find_camera(source) is None and geo.options.hfov_deg is None:
        return "no camera file (--camera) or field of view (--hfov)"
    if not telemetry_has_heading(telemetry, geo.options):
        return f"{telemetry} has no heading (--heading DEGREES)"
    return None


def _map_tracks(source: str, out: Path, telemetry: Path, summary: dict, geo: GeoRequest,
                note: Callable[[str], None]) -> dict:
    """Map the new tracks (``crowdtrack geo``'s files and report in ``out``) with the camera of
    ``--camera``, a ``camera.json`` in or beside the source, or ``--hfov``."""
    from crowdtrack.jobs.georeference import VideoFacts, find_camera, georeference

    camera = geo.camera or find_camera(source)
    w, h = summary["frame_size"] or (None, None)
    facts = VideoFacts(summary["frames"], summary["source_fps"], w, h)
    video = out / "tracks.mp4" if (out / "tracks.mp4").is_file() else Path(source) if Path(source).exists() else None
    result = georeference(out / "tracks.txt", telemetry, out, camera=camera, facts=facts, options=geo.options,
                        lines=geo.lines, video=video, report=geo.report, title=f"crowdtrack: {summary['source']}")
    note(f"on the map: {', '.join(result['files'])} in {out}"
         + (f" (assumed: {', '.join(result['assumed'])})" if result["assumed"] else ""))
    return {"files": result["files"], "assumed": result["assumed"]}

