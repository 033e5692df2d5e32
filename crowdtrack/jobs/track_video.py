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

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from crowdtrack.datasets import dataset_altitude
from crowdtrack.errors import ConfigError, InputError, RunInterruptedError, check_range
from crowdtrack.io.outputs import check_output_folder, make_output_folder, write_json
from crowdtrack.io.source import FrameSource
from crowdtrack.jobs._online import CHECKPOINT, CHECKPOINT_VERSION, MAX_ALTITUDE_M, Settings, run
from crowdtrack.jobs.georeference import GeoOptions
from crowdtrack.track.config import PRESETS as TRACKER_PRESETS
from crowdtrack.track.config import TrackerConfig, parse_settings, with_overrides
from crowdtrack.track.config import preset as tracker_preset
from crowdtrack.track.lag import DEFAULT_LAG_S, default_lag_s
from crowdtrack.types import MotTable

if TYPE_CHECKING:
    from crowdtrack.geo.camera import Intrinsics
    from crowdtrack.io.camera_file import CameraFile
    from crowdtrack.jobs._online import FrameObserver, OnlineProgress
    from crowdtrack.jobs.live import LiveRequest
    from crowdtrack.localise.infer import Localiser
    from crowdtrack.track.classify import CropClassifier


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
                    altitude_m: float | None = None, video: bool = False, option: str = "--tracker",
                    lag_s: float | None = None) -> Settings:
    """The online system's settings from a tracker preset (or configuration), ``--set`` style
    overrides (``["gate.radius_px=12"]`` or a mapping) and the four modules' switches.

    ``lag_s`` (default: 2 s for our presets, 0 for the paper's, :func:`crowdtrack.track.lag.default_lag_s`)
    writes each frame that late, settled by the frames after it."""
    config = tracker_config(tracker, option) if isinstance(tracker, str) else tracker
    values = read_settings(overrides) if not isinstance(overrides, Mapping) else dict(overrides)
    config = with_overrides(config, values)
    config = config.with_modules(alt=config.gate.altitude and alt, cls=cls, ddcf=ddcf)
    check_range(altitude_m, "--altitude", 0.0, MAX_ALTITUDE_M, low_open=True)
    if lag_s is None:
        lag_s = default_lag_s(tracker) if isinstance(tracker, str) else DEFAULT_LAG_S
    return Settings(tracker=config, cmc=cmc, altitude_m=altitude_m, video=video, lag_s=lag_s)


def assumed_altitude(dataset: str | None, altitude_m: float | None, telemetry: Path | None) -> float | None:
    """The altitude to assume: ``altitude_m`` if given, else the dataset's (``--preset``) without telemetry.

    Lenient, for ``crowdtrack batch``, whose ``--altitude`` and ``--preset`` are for the sources without
    telemetry; ``crowdtrack track`` first refuses the contradictions (:func:`check_altitude_options`).
    """
    if dataset is not None and dataset_altitude(dataset) is None:
        raise ConfigError("--preset", f"unknown dataset {dataset!r}; choose dronecrowd or upcount")
    if altitude_m is None and telemetry is None and dataset is not None:
        return dataset_altitude(dataset)
    return altitude_m


def check_altitude_options(dataset: str | None, altitude_m: float | None, telemetry: Path | None) -> None:
    """Refuse two sources of one run's altitude: ``--altitude`` and ``--preset`` each give it for a video
    without telemetry, so beside ``--telemetry`` (or each other) one of them would be silently ignored.

    Raises:
        ConfigError: naming the option that would not be used.
    """
    if altitude_m is not None and telemetry is not None:
        raise ConfigError("--altitude", f"is the altitude without telemetry, and {telemetry} gives it: give one of "
                                        "--altitude and --telemetry")
    if dataset is not None and telemetry is not None:
        raise ConfigError("--preset", f"assumes its dataset's altitude without telemetry, and {telemetry} gives it: "
                                      "give one of --preset and --telemetry")
    if dataset is not None and altitude_m is not None:
        raise ConfigError("--preset", f"assumes {dataset}'s altitude, and --altitude gives another: give one of them")


def tracker_config(name: str, option: str = "--tracker") -> TrackerConfig:
    """A tracker preset by name, an unknown one refused naming ``option``."""
    if name not in TRACKER_PRESETS:
        raise ConfigError(option, f"unknown tracker {name!r}; choose one of {', '.join(TRACKER_PRESETS)}")
    return tracker_preset(name)


def read_settings(items: Sequence[str]) -> dict[str, object]:
    """``--set NAME=VALUE`` items as values; a value YAML cannot take (a date like 2026-13-45) is
    refused as a setting, not as a crash of the YAML reader."""
    try:
        return parse_settings(list(items))
    except (ValueError, OverflowError, RecursionError) as err:
        raise ConfigError("--set", f"cannot read a value: {' '.join(str(err).split())[:120]}") from None


@dataclass(frozen=True, slots=True, eq=False)
class _Inputs:
    """What a tracking run reads before its first frame."""

    frames: FrameSource
    altitudes: np.ndarray | None
    unmapped: str | None
    resume: tuple[dict, dict] | None
    scale_reason: str = ""


def track_video(source: str | Path, out: str | Path, *, telemetry: str | Path | None = None,
                camera: str | Path | None = None, lines: str | Path | None = None, weights: str | Path | None = None,
                tracker: str | TrackerConfig = "crowdtrack", overrides: Sequence[str] | Mapping[str, object] = (),
                cmc: bool = True, alt: bool = True, cls: bool = True, ddcf: bool = True,
                altitude_m: float | None = None, dataset: str | None = None, video: bool = False,
                report: bool = True, geo_options: GeoOptions | None = None, overwrite: bool = False,
                resume: bool = False, progress: Callable[[OnlineProgress], None] | None = None,
                log: Callable[[str], None] | None = None, stop: Callable[[], bool] | None = None,
                lag_s: float | None = None, live: LiveRequest | None = None,
                models: tuple[Localiser, CropClassifier | None] | None = None, scale: float | str = "auto",
                precision: str = "auto") -> Run:
    """Track and count the people of a drone video, online; with ``telemetry``, also put them on the map.

    Args:
        source: a video file (MP4, MOV, AVI, MKV), a folder of numbered frames, or a stream URL.
        out: the run's folder (refused when it holds files, unless ``overwrite`` or ``resume``).
        telemetry: the flight's telemetry (crowdtrack CSV, DJI .SRT, AirData/FlightReader CSV,
            UP-COUNT-TRACK GPS txt): its altitude drives the altitude-aware parts, and with a
            known camera and heading the tracks go on the map.
        camera: the camera file for the map (default: ``camera.json`` in or beside ``source``,
            unless the field of view is given in ``geo_options``).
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
        lag_s: write each frame of ``tracks.txt`` this many seconds late, settled by what came after
            (tracks written back from their first detection, coasting gaps corrected); default 2 s
            for our presets, 0 (strictly online, as the paper) for ``paper``, ``paper-alt`` and
            ``reference``.
        report: with the map, also write ``report.html``.
        geo_options: how to geo-reference (heading, field of view, time offset, ...).
        overwrite: replace the earlier run in ``out`` (the folder is emptied first).
        resume: continue the interrupted run in ``out`` from its checkpoint (the same source and
            options as the first time); the tracks are the same as those of an uninterrupted run.
        progress: called after every frame with where the run stands (frame, frames per second,
            latency, skipped frames, queues: :class:`~crowdtrack.jobs._online.OnlineProgress`).
        log: called with what the user should know (the notes of the returned run, as they arise).
        stop: asked after every frame; True stops the run there, checkpointed for ``resume``.
        models: the localiser and crop classifier already loaded (``weights`` is then not read): a
            worker of ``crowdtrack batch`` loads them once for all its videos.
        live: serve the run live while it goes (``--serve``: :mod:`crowdtrack.jobs.live`); the
            server is bound and the alerts' inputs read before the first frame.
        scale: the localiser's input scale: ``"auto"`` shrinks the frames where the telemetry's
            highest altitude and the camera say people stay at least
            :data:`~crowdtrack.localise.scale.MIN_PERSON_PX` wide (1 without them), ``"native"`` never,
            or a number in (0, 1].
        precision: the localiser's arithmetic: ``"auto"`` (bf16 where the CPU computes it natively,
            else fp32), ``"fp32"`` or ``"bf16"``.

    Raises:
        CrowdtrackError: for a bad input or option, before any frame is processed.
        RunInterruptedError: when ``stop`` ended the run (after its checkpoint was written).
    """
    from crowdtrack.io.weights import load_classifier, load_localiser
    from crowdtrack.localise.precision import choose_precision, with_precision

    notes: list[str] = []

    def note(text: str) -> None:
        notes.append(text)
        if log is not None:
            log(text)

    out = Path(out)
    telemetry = Path(telemetry) if telemetry is not None else None
    geo = GeoRequest(Path(camera) if camera is not None else None, geo_options or GeoOptions(),
                     Path(lines) if lines is not None else None, report)
    check_altitude_options(dataset, altitude_m, telemetry)
    altitude_m = assumed_altitude(dataset, altitude_m, telemetry)
    settings = online_settings(tracker, overrides, cmc=cmc, alt=alt, cls=cls, ddcf=ddcf, altitude_m=altitude_m,
                               video=video, lag_s=lag_s)
    localiser_path, classifier_path = weight_files(Path(weights) if weights is not None else None)
    if resume and overwrite:
        raise ConfigError("--resume", "continues the run in --out; --overwrite would replace it: give one of them")
    if not resume:
        check_output_folder(out, "--out", fresh=True, overwrite=overwrite)
    check_scale(scale)
    arithmetic, arithmetic_why = choose_precision(precision)
    settings = replace(settings, precision=arithmetic)
    check_camera_file(geo.camera)
    inputs, settings = _read_inputs(str(source), out, telemetry, geo, settings, resume, scale)
    _note_inputs(inputs, settings, arithmetic_why, note)
    plan = _plan_live(live, str(source), inputs, telemetry, geo, note)
    localiser, classifier = models or (load_localiser(localiser_path), load_classifier(classifier_path)
                                       if settings.tracker.classify else None)
    classifier = classifier if settings.tracker.classify else None
    localiser = with_precision(localiser, settings.precision)
    if inputs.resume is None and resume:  # a finished run: only the map may be missing
        summary = _finished_summary(out)
        note(f"the run in {out} is finished ({summary['frames']} frames); nothing to resume")
        _live_session(plan, out, note, start=False)
    else:
        if not resume:
            make_output_folder(out, clear=overwrite)
        session = _live_session(plan, out, note, stop=stop)
        ended_well = False
        try:
            summary = _track(str(source), out, inputs, settings, localiser, classifier, progress, stop, note,
                             session.monitor.on_frame if session is not None else None,
                             {"precision_reason": arithmetic_why})
            summary = _map_if_mapped(str(source), out, telemetry, summary, geo, inputs, note)
            ended_well = True
        finally:
            if session is not None:
                session.close(ended_well)
    summary = _map_if_mapped(str(source), out, telemetry, summary, geo, inputs, note)
    return Run(out, summary, tuple(notes))


def _note_inputs(inputs: _Inputs, settings: Settings, precision_why: str, note: Callable[[str], None]) -> None:
    """Tell the user what was chosen for them, or cannot be done, before the first frame."""
    if settings.input_scale < 1.0:
        note(f"the localiser sees the frames at {settings.input_scale:g} x their size ({inputs.scale_reason}; "
             "--scale native keeps them whole)")
    if settings.precision != "fp32":
        note(f"the localiser computes in {settings.precision} ({precision_why})")
    if inputs.unmapped:
        note(f"{inputs.unmapped}: the tracks will not be put on the map")


def check_scale(scale: float | str) -> None:
    """Refuse a ``--scale`` that is neither auto, native nor a number from 1/16 to 1 (a frame shrunk
    further leaves the network too few pixels to find anyone in)."""
    from crowdtrack.localise.scale import SCALE_STEP

    if scale in ("auto", "native"):
        return
    try:
        value = float(scale)
    except (TypeError, ValueError):
        raise ConfigError("--scale", f"must be auto, native or a number from {SCALE_STEP:g} to 1, got {scale!r}"
                          ) from None
    check_range(value, "--scale", SCALE_STEP, 1.0)


def check_camera_file(camera: Path | None) -> None:
    """Read a given ``--camera`` whole, with or without telemetry: ``--scale auto`` and the map both use
    it, and a missing or broken one must not be skipped quietly (the run would assume no camera).

    Raises:
        InputError: naming the file, as :func:`crowdtrack.io.camera_file.read_camera` does.
    """
    from crowdtrack.io.camera_file import read_camera

    if camera is not None:
        read_camera(camera)


def choose_scale(scale: float | str, source: str, frames: FrameSource, altitudes: np.ndarray | None,
                 telemetry: Path | None, geo: GeoRequest, altitude_m: float | None) -> tuple[float, str]:
    """The localiser's input scale for ``--scale`` and why (see :mod:`crowdtrack.localise.scale`)."""
    from crowdtrack.localise.scale import MIN_PERSON_PX, input_scale, smallest_person_px

    if scale == "native":
        return 1.0, "--scale native"
    if scale != "auto":
        return float(scale), "--scale"
    highest = float(np.max(altitudes)) if altitudes is not None and len(altitudes) else altitude_m
    if highest is None:
        return 1.0, "no altitude (telemetry or --altitude)"
    camera = _camera_intrinsics(source, frames, geo)
    if camera is None:
        return 1.0, "no camera file or field of view"
    pitch = _most_tilted_pitch(telemetry, geo)
    vfov = 2.0 * float(np.degrees(np.arctan(camera.height / 2.0 / camera.fy)))
    person = smallest_person_px(camera.fx, highest, pitch, vfov)
    return input_scale(person, MIN_PERSON_PX), f"people at least {person:.1f} px wide at {highest:.0f} m"


def _camera_intrinsics(source: str, frames: FrameSource, geo: GeoRequest) -> Intrinsics | None:
    """The camera's intrinsics from ``--camera``, a camera.json beside the source or ``--hfov`` (None: unknown,
    or a camera file of another frame size, which the map step refuses in its own words)."""
    try:
        return source_camera(source, geo, frames).intr
    except (InputError, ConfigError):
        return None


def camera_path(source: str, geo: GeoRequest) -> Path | None:
    """The camera file of a run: ``--camera``, else (without ``--hfov``) a camera.json in or beside the source."""
    from crowdtrack.jobs.georeference import find_camera

    return geo.camera or (find_camera(source) if geo.options.hfov_deg is None else None)


def source_camera(source: str, geo: GeoRequest, frames: FrameSource) -> CameraFile:
    """The source's camera (:func:`camera_path` or ``--hfov``) for its frame size.

    Raises:
        InputError, ConfigError: as :func:`crowdtrack.jobs.georeference.camera_for` does.
    """
    from crowdtrack.jobs.georeference import VideoFacts, camera_for

    width, height = frames.size or (None, None)
    return camera_for(camera_path(source, geo), VideoFacts(frames.frame_count, frames.fps, width, height),
                      geo.options.hfov_deg)


def _most_tilted_pitch(telemetry: Path | None, geo: GeoRequest) -> float:
    """The gimbal pitch farthest from straight down over the flight (-90 without one)."""
    if geo.options.pitch_deg is not None:
        return float(geo.options.pitch_deg)
    if telemetry is None:
        return -90.0
    from crowdtrack.io.telemetry import read_telemetry

    pitch = read_telemetry(telemetry, geo.options.telemetry_format).pitch_deg
    return float(np.max(pitch)) if pitch is not None and len(pitch) else -90.0


def _plan_live(live: LiveRequest | None, source: str, inputs: _Inputs, telemetry: Path | None, geo: GeoRequest,
               note: Callable[[str], None]) -> object | None:
    """With ``live``: its socket bound and its inputs read, before the first frame (else None)."""
    if live is None:
        return None
    from crowdtrack.jobs.live import plan_live

    return plan_live(live, source, inputs.frames, telemetry, geo, inputs.unmapped, note)


def _map_if_mapped(source: str, out: Path, telemetry: Path | None, summary: dict, geo: GeoRequest, inputs: _Inputs,
                   note: Callable[[str], None]) -> dict:
    """The tracks on the map (once) when the telemetry and the camera allow it."""
    if telemetry is not None and not inputs.unmapped and "geo" not in summary:
        summary["geo"] = _map_tracks(source, out, telemetry, summary, geo, note)
        write_json(out / "summary.json", summary)
    return summary


def _live_session(plan: object | None, out: Path, note: Callable[[str], None], start: bool = True,
                  stop: Callable[[], bool] | None = None) -> object | None:
    """The live monitor and its server, started (None without ``live``; not ``start``: its socket closed)."""
    if plan is None:
        return None
    from crowdtrack.jobs.live import LiveSession

    if not start:
        plan.sock.close()  # type: ignore[attr-defined]
        return None
    try:
        return LiveSession(plan, out, note, stop)  # type: ignore[arg-type]
    except BaseException:
        plan.sock.close()  # type: ignore[attr-defined]
        raise


def _track(source: str, out: Path, inputs: _Inputs, settings: Settings, localiser: Localiser,
           classifier: CropClassifier | None, progress: Callable[[OnlineProgress], None] | None,
           stop: Callable[[], bool] | None, note: Callable[[str], None],
           on_frame: FrameObserver | None = None, reasons: dict[str, str] | None = None) -> dict:
    """The online run itself; a video that decoded short of its frames (or damaged) is noted."""
    about = {"source_path": source, "source_bytes": _source_bytes(source), "input_scale_reason": inputs.scale_reason,
             **(reasons or {})}
    summary = run(inputs.frames, out, settings, localiser, classifier, inputs.altitudes, progress,
                  resume=inputs.resume, stop=stop, about=about, on_frame=on_frame)
    if summary["interrupted"]:
        raise RunInterruptedError(f"{out}: stopped after frame {summary['frames']}; continue with the same "
                                  "command and --resume")
    problem = inputs.frames.problem()
    if problem:
        note(f"warning: {source}: {problem}")
        summary["warnings"] = [f"{source}: {problem}"]
        write_json(out / "summary.json", summary)
    return summary


def _read_inputs(source: str, out: Path, telemetry: Path | None, geo: GeoRequest, settings: Settings,
                 resume: bool, scale: float | str = "auto") -> tuple[_Inputs, Settings]:
    """Open the source (after the checkpoint's frame, when resuming), read the telemetry's altitudes and
    check everything the map needs, so that no problem is found after the tracking; choose the
    localiser's input scale (the settings returned have it)."""
    from crowdtrack.io.source import is_stream, open_source
    from crowdtrack.jobs.georeference import telemetry_altitudes

    state = _checkpoint(out, source, settings) if resume else None
    finished = _finished_summary(out) if resume and state is None else None
    start = max(int(state[0]["frame"]), 1) if state is not None else 1  # the checkpoint's frame is decoded again
    frames = open_source(source, start=start)
    altitudes = telemetry_altitudes(telemetry, frames.frame_count, frames.fps, geo.options) \
        if telemetry is not None else None
    unmapped = why_not_mapped(source, telemetry, geo) if telemetry is not None else None
    if telemetry is not None and not unmapped and not is_stream(source):
        check_map_inputs(source, telemetry, geo, frames)
    chosen, why = choose_scale(scale, source, frames, altitudes, telemetry, geo, settings.altitude_m)
    settings = replace(settings, input_scale=chosen)
    if state is not None or finished is not None:  # a finished run too: only its map may be added
        _check_resumed_settings(out, state[0] if state is not None else finished, settings)
    return _Inputs(frames, altitudes, unmapped, state, why), settings


def _checkpoint(out: Path, source: str, settings: Settings) -> tuple[dict, dict] | None:
    """The checkpoint ``--resume`` continues from (None: the run is finished), checked to be of this
    source with these settings."""
    from crowdtrack.io.checkpoint import read_checkpoint
    from crowdtrack.io.source import is_stream

    if is_stream(source):
        raise ConfigError("--resume", "a live stream cannot be resumed (its frames are gone)")
    if settings.video:
        raise ConfigError("--resume", "a run with --video cannot be resumed (its tracks.mp4 is not continued); "
                                      "start it again with --overwrite")
    summary_path = out / "summary.json"
    if not (out / CHECKPOINT).is_file():
        summary = _finished_summary(out) if summary_path.is_file() else None
        if summary is None:
            raise InputError(out, "holds no run to resume (no checkpoint.npz or summary.json); start it without "
                                  "--resume")
        _check_resumed_source(out, source, summary)  # the summary holds what the checkpoint's "about" held
        return None
    state, arrays = read_checkpoint(out / CHECKPOINT)
    if state.get("version") != CHECKPOINT_VERSION:
        raise InputError(out / CHECKPOINT, "written by another version of crowdtrack; start the run again with "
                                           "--overwrite")
    about = state.get("about", {})
    _check_resumed_source(out, source, about if isinstance(about, dict) else {})
    return state, arrays


def _check_resumed_source(out: Path, source: str, about: dict) -> None:
    """Refuse to resume (or add the map to) a run of another source, or of a file changed since: its
    tracks would be another video's, in this one's folder."""
    then = about.get("source_path")
    if about.get("source_bytes") != _source_bytes(source) or Path(str(then or "")).name != Path(source).name:
        raise ConfigError("--resume", f"the run in {out} (--out) tracked {then!r}, not {source!r} (or the file has "
                                      "changed since); resume it with its own source")


def _check_resumed_settings(out: Path, state: dict, settings: Settings) -> None:
    """Refuse to resume a run that was started with other settings."""
    now = json.loads(json.dumps(settings.to_dict()))
    then = {k: v for k, v in state.get("settings", {}).items() if k in now}
    if now != then:
        differ = sorted(k for k in now if now[k] != then.get(k))
        raise InputError(out, f"the run there was started with other settings ({', '.join(differ)}); resume it "
                              "with the options it was started with")


def _finished_summary(out: Path) -> dict:
    from crowdtrack.config import parse_json, read_text

    summary = parse_json(read_text(out / "summary.json", "summary.json"), out / "summary.json")
    if not isinstance(summary, dict) or not summary.get("finished"):
        raise InputError(out / "summary.json", "is not a finished run's, and there is no checkpoint to resume from")
    return summary


def _source_bytes(source: str) -> int | None:
    """Size of a video file (a folder: its number of entries), to tell a resumed source from another."""
    path = Path(source)
    if path.is_file():
        return path.stat().st_size
    if path.is_dir():
        return sum(1 for _ in path.iterdir())
    return None


def weight_files(weights: Path | None) -> tuple[Path | None, Path | None]:
    """The localiser's and the classifier's weights files of ``--weights`` (None: the shipped one).

    ``weights`` is a localiser checkpoint, a folder with ``dot-lite.pt`` (or ``best.pt``, as
    ``crowdtrack train localiser`` names it) and/or ``cls.pt``, or the name of shipped localiser
    weights (``shipped``, ``fast``).

    Raises:
        InputError: when ``weights`` is neither.
    """
    from crowdtrack.io.weights import NAMED_LOCALISERS, named_localiser

    if weights is None:
        return None, None
    if str(weights) in NAMED_LOCALISERS and not weights.exists():
        return named_localiser(weights), None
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


def check_map_inputs(source: str, telemetry: Path, geo: GeoRequest, frames: FrameSource) -> None:
    """Read what the map step after tracking will read (the camera file, the lines, the telemetry against
    the video's length, the camera's origin and the lines against the flight's positions) and refuse
    what it would refuse, before the first frame."""
    from crowdtrack.io.telemetry import read_telemetry
    from crowdtrack.io.zones import read_lines_and_zones
    from crowdtrack.jobs.georeference import aligned_poses, check_near_flight

    cam = source_camera(source, geo, frames)
    shapes = read_lines_and_zones(geo.lines) if geo.lines is not None else None
    tel = read_telemetry(telemetry, geo.options.telemetry_format)
    check_near_flight(cam, camera_path(source, geo), shapes, geo.lines, tel.lat, tel.lon)
    if frames.frame_count > 0:
        aligned_poses(tel, frames.frame_count, frames.fps, geo.options)


def _is_stream(source: str) -> bool:
    from crowdtrack.io.source import is_stream

    return is_stream(source)


def _telemetry_frames(telemetry: Path, fps: float, options: GeoOptions) -> int:
    """The frames the telemetry covers (a one-row-per-frame log: its rows, so that a stream that
    delivered fewer frames than the flight's rows still maps)."""
    from crowdtrack.io.telemetry import read_telemetry
    from crowdtrack.jobs.georeference import telemetry_frames

    return telemetry_frames(read_telemetry(telemetry, options.telemetry_format), fps, options.offset_s)


def _map_tracks(source: str, out: Path, telemetry: Path, summary: dict, geo: GeoRequest,
                note: Callable[[str], None]) -> dict:
    """Map the new tracks (``crowdtrack geo``'s files and report in ``out``) with the camera of
    ``--camera``, a ``camera.json`` in or beside the source, or ``--hfov``."""
    from crowdtrack.jobs.georeference import VideoFacts, georeference

    camera = camera_path(source, geo)
    w, h = summary["frame_size"] or (None, None)
    claimed = (summary.get("decoding") or {}).get("frames_claimed") or 0
    if summary["frames"] and _is_stream(source):  # a stream's length was not known: the telemetry's is its flight's
        claimed = max(claimed, _telemetry_frames(telemetry, summary["source_fps"], geo.options))
    facts = VideoFacts(max(summary["frames"], claimed), summary["source_fps"], w, h)
    video = out / "tracks.mp4" if (out / "tracks.mp4").is_file() else Path(source) if Path(source).exists() else None
    result = georeference(out / "tracks.txt", telemetry, out, camera=camera, facts=facts, options=geo.options,
                          lines=geo.lines, video=video, report=geo.report, title=f"crowdtrack: {summary['source']}",
                          overwrite=True)
    note(f"on the map: {', '.join(result['files'])} in {out}"
         + (f" (assumed: {', '.join(result['assumed'])})" if result["assumed"] else ""))
    return {"files": result["files"], "assumed": result["assumed"]}

