"""``crowdtrack track``, ``demo``, ``track-dets`` and ``ablation``: the tracker on videos, on detection
files, and in the paper's ablation."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from crowdtrack.cli._common import Settings, frame_size, stop_on_sigint, warn, write_json
from crowdtrack.errors import ConfigError

if TYPE_CHECKING:
    from crowdtrack.jobs._online import OnlineProgress


def track_command(
    source: Annotated[str, typer.Argument(help="Video file (MP4, MOV, AVI, MKV), folder of numbered frames, or "
                                               "stream URL (rtsp://, udp://, ...).")],
    out: Annotated[Path, typer.Option(help="Output folder: tracks.txt, summary.json (and tracks.mp4); a new or "
                                           "empty folder, or an earlier run's with --overwrite.")],
    telemetry: Annotated[Path | None, typer.Option(help="Flight telemetry (crowdtrack CSV, DJI .SRT, AirData or "
                                                        "FlightReader CSV, UP-COUNT-TRACK GPS txt): its altitude "
                                                        "drives the altitude-aware parts, and the tracks go on the "
                                                        "map.")] = None,
    preset: Annotated[str | None, typer.Option(help="dronecrowd or upcount: the altitude to assume without "
                                                    "telemetry (100 m, 60 m).")] = None,
    altitude: Annotated[float | None, typer.Option(help="Altitude of every frame, m, without telemetry.")] = None,
    weights: Annotated[Path | None, typer.Option(help="A localiser checkpoint, or a folder with dot-lite.pt (or "
                                                      "best.pt) and/or cls.pt (crop classifier), or 'fast': the "
                                                      "thinner shipped localiser (about twice as fast, a little "
                                                      "less accurate); default: the shipped weights.")] = None,
    tracker: Annotated[str, typer.Option(help="Tracker preset: crowdtrack, paper, paper-alt, reference.")
                       ] = "crowdtrack",
    no_cmc: Annotated[bool, typer.Option("--no-cmc", help="No camera motion compensation.")] = False,
    no_alt: Annotated[bool, typer.Option("--no-alt", help="No altitude-aware gate.")] = False,
    no_cls: Annotated[bool, typer.Option("--no-cls", help="No crop-classifier validation.")] = False,
    no_ddcf: Annotated[bool, typer.Option("--no-ddcf", help="No correlation filters.")] = False,
    video: Annotated[bool, typer.Option("--video", help="Also write tracks.mp4 with points and trails.")] = False,
    settings: Settings = None,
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
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the earlier run in --out.")] = False,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the interrupted run in --out from its last "
                                                          "checkpoint (same SOURCE and options): the tracks come "
                                                          "out as if it had never stopped.")] = False,
    lag: Annotated[float | None, typer.Option(help="Write each frame of tracks.txt this many seconds late, settled "
                                                   "by what came after (tracks written back from their first "
                                                   "detection, coasting gaps corrected); 0: strictly online. "
                                                   "Default: 2 for crowdtrack, 0 for the paper's presets.")] = None,
    scale: Annotated[str, typer.Option(help="The localiser's input scale: auto shrinks the frames where the "
                                            "telemetry's highest altitude and the camera say people stay at "
                                            "least 12 px wide (faster; 1 without them), native never, or a "
                                            "number from 0.0625 to 1.")] = "auto",
    precision: Annotated[str, typer.Option(help="The localiser's arithmetic: auto (bf16 where the CPU computes it "
                                                "natively: AMX or AVX-512 BF16; else fp32), fp32 or bf16.")
                         ] = "auto",
    serve: Annotated[str | None, typer.Option(metavar="[HOST:]PORT", help="Serve a live page while tracking: the "
                                                                         "frame, the map, counts and alerts (host "
                                                                         "default 127.0.0.1; another address needs "
                                                                         "a token).")] = None,
    token: Annotated[str | None, typer.Option(help="With --serve: the token every request must carry (?token= or "
                                                   "Authorization: Bearer); default: none on 127.0.0.1, a new "
                                                   "random one, printed, elsewhere.")] = None,
    linger: Annotated[float, typer.Option(help="With --serve: keep serving this many seconds after the source "
                                               "ends and the report is written.")] = 0.0,
    alert_webhook: Annotated[str | None, typer.Option(help="With --serve: POST every alert as JSON to this "
                                                           "http(s) URL (also written to alerts.jsonl).")] = None,
) -> None:
    """Track and count the people of a drone video, online, with every module of the paper; with
    --telemetry, also put them on the map (crowdtrack geo's files and report.html). Ctrl-C stops at
    the next frame with a checkpoint that --resume continues from. With --serve, a live page shows the
    run as it goes, with the alerts of the --lines file (alerts.jsonl)."""
    from rich.progress import Progress

    from crowdtrack.cli.geo import geo_options
    from crowdtrack.jobs.track_video import track_video

    options = geo_options(telemetry_offset=telemetry_offset, heading=heading, hfov=hfov)
    live = live_request(serve, token, linger, alert_webhook)
    with Progress(transient=True) as bar, stop_on_sigint() as stop:
        task = bar.add_task("tracking", total=None)

        def progress(at: OnlineProgress) -> None:
            skipped = f", {at.dropped} skipped" if at.dropped else ""
            bar.update(task, completed=at.frame, description=f"tracking, {at.fps:.1f} fps, {at.latency_ms:.0f} ms "
                                                             f"behind{skipped}")

        def log(text: str) -> None:
            if text.startswith("warning: "):
                warn(text.removeprefix("warning: "))
            else:
                bar.console.print(text, markup=False, highlight=False, soft_wrap=True)

        run = track_video(source, out, telemetry=telemetry, camera=camera, lines=lines, weights=weights,
                          tracker=tracker, overrides=settings or [], cmc=not no_cmc, alt=not no_alt,
                          cls=not no_cls, ddcf=not no_ddcf, altitude_m=altitude, dataset=preset, video=video,
                          report=not no_report, geo_options=options, overwrite=overwrite, resume=resume,
                          progress=progress, log=log, stop=stop, lag_s=lag, live=live, scale=scale,
                          precision=precision)
    summary = run.summary
    typer.echo(f"{summary['frames']} frames at {summary['fps']:.1f} fps, {summary['unique_count']} people counted; "
               f"wrote {out / 'tracks.txt'} and {out / 'summary.json'}"
               + (f" ({summary['dropped_frames']} frames dropped)" if summary["dropped_frames"] else ""))


def live_request(serve: str | None, token: str | None, linger: float, webhook: str | None) -> object | None:
    """The --serve options as a ``LiveRequest`` (None without --serve; its options alone are refused)."""
    from crowdtrack.jobs.live import LiveRequest, parse_serve

    if serve is None:
        for name, value in (("--token", token), ("--alert-webhook", webhook), ("--linger", linger or None)):
            if value is not None:
                raise ConfigError(name, "serves the live page: give --serve [HOST:]PORT with it")
        return None
    host, port = parse_serve(serve)
    return LiveRequest(host, port, token=token, linger_s=linger, webhook=webhook)


def demo_command(
    out: Annotated[Path, typer.Option(help="Folder for the clip and the results.")] = Path("demo-run"),
    frames: Annotated[int, typer.Option(min=2, max=3000, help="Frames of the clip.")] = 100,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the clip.")] = 1,
) -> None:
    """Render a short crowdtrack sim clip (a moving drone over a crowd), track it with every module, and
    score the tracks against the clip's exact ground truth (the same numbers on every run)."""
    from crowdtrack.cli.report import render_eval
    from crowdtrack.jobs.demo import demo

    result = demo(out, frames=frames, seed=seed, log=typer.echo)
    render_eval(result.results)
    typer.echo(f"{result.run.unique_count} people counted ({result.people} in the ground truth), "
               f"{result.run.fps:.1f} fps for the whole pipeline; results in {out / 'tracks'}")


def track_dets_command(
    dets: Annotated[Path, typer.Option(help="Detection folder: one <seq>.txt of MOT rows per sequence.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt tracks (MOT, 20 x 20 boxes).")],
    preset: Annotated[str, typer.Option(help="Tracker: paper, paper-alt, reference, crowdtrack.")] = "crowdtrack",
    altitude: Annotated[str | None, typer.Option(
        help="Flight altitude: 'dronecrowd' (the emulated one), metres, or a folder of <seq>.txt per-frame files.")
    ] = None,
    gt: Annotated[Path | None, typer.Option(help="Ground-truth folder, for the sequence lengths (and image sizes).")
                  ] = None,
    method: Annotated[str, typer.Option(help="online (the point tracker) or gog (the offline baseline).")] = "online",
    size: Annotated[str | None, typer.Option(
        "--frame-size", help="Image size WIDTHxHEIGHT, e.g. 1920x1080 (default: imWidth/imHeight of --gt's "
                             "seqinfo.ini, if there).")
    ] = None,
    settings: Settings = None,
    lag: Annotated[float | None, typer.Option(help="Write each frame this many seconds late, settled by what "
                                                   "came after (tracks back-filled from their first detection, "
                                                   "coasting gaps corrected); 0: strictly online. Default: 2 for "
                                                   "the crowdtrack preset, 0 for the paper's.")] = None,
    fps: Annotated[float | None, typer.Option(help="Frame rate of the sequences, for --lag (default: frameRate of "
                                                   "--gt's seqinfo.ini, else 25).")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the earlier run in --out.")] = False,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the interrupted run in --out (same options): "
                                                          "finished sequences are kept.")] = False,
) -> None:
    """Track point detections with the point tracker (or GOG), one file per sequence, each written whole
    when it is done (every input is read first)."""
    from rich.progress import Progress

    from crowdtrack.io.outputs import check_not_an_input
    from crowdtrack.io.sequences import list_gt_sequences, read_seqinfo
    from crowdtrack.jobs.track_detections import track_detections
    from crowdtrack.jobs.track_video import read_settings, tracker_config
    from crowdtrack.offline.gog import GOGConfig
    from crowdtrack.track.config import with_overrides
    from crowdtrack.track.lag import default_lag_s, lag_frames

    check_not_an_input(out, "--out", {"--gt": gt}, holds=True)  # --overwrite would empty it
    if method not in ("online", "gog"):
        raise ConfigError("--method", f"unknown method {method!r}; choose online or gog")
    if method == "gog" and settings:
        raise ConfigError("--set", "changes settings of the online tracker, not of gog")
    config = (with_overrides(tracker_config(preset, "--preset"), read_settings(settings or []))
              if method == "online" else GOGConfig())
    lengths, sizes, rates = None, None, {}
    if gt is not None:
        infos = [read_seqinfo(gt / n / "seqinfo.ini", n) for n in list_gt_sequences(gt)]
        lengths = {i.name: i.length for i in infos}
        sizes = {i.name: (i.width, i.height) for i in infos if i.width and i.height}
        rates = {i.name: i.frame_rate for i in infos if i.frame_rate}
    if size is not None:
        sizes = frame_size(size)
    if fps is not None and not (math.isfinite(fps) and 0 < fps <= 1000):
        raise ConfigError("--fps", f"must be a frame rate in (0, 1000], got {fps}")
    lag_s = default_lag_s(preset) if lag is None else lag
    lag_frames(lag_s, 25.0)  # refuses a bad --lag
    names = sorted(p.stem for p in dets.glob("*.txt")) if dets.is_dir() else []
    lags = {name: lag_frames(lag_s, fps or rates.get(name) or 25.0) for name in names} if method == "online" else 0
    with Progress(transient=True) as bar:
        task = bar.add_task("tracking", total=None)

        def progress(name: str, frame: int, frames: int) -> None:
            bar.update(task, description=f"tracking {name}", completed=frame, total=frames)

        written = track_detections(dets, out, config, altitude=altitude, num_frames=lengths, frame_size=sizes,
                                   progress=progress, lag=lags, overwrite=overwrite, resume=resume)
    typer.echo(f"wrote {len(written)} track files to {out}")


def ablation_command(
    data: Annotated[Path, typer.Option(help="Folder holding crowdtrack sim sequences (any depth).")],
    out: Annotated[Path, typer.Option(help="Folder for ablation.md and ablation.json.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the JSON here.")] = None,
    remove_duplicates: Annotated[bool, typer.Option(
        help="Remove duplicate tracks in every paper row, as BoT-SORT does (not in the paper).")] = False,
    lag: Annotated[float, typer.Option(help="The crowdtrack row's lag, s (the paper's rows are strictly "
                                            "online).")] = 2.0,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an earlier ablation's files in --out.")
                         ] = False,
    address: Annotated[str | None, typer.Option(help="Run one task per sequence on Ray: local (a cluster started "
                                                     "here), auto, HOST:PORT or ray://HOST:PORT (pip install "
                                                     "'crowdtrack[batch]').")] = None,
    workers: Annotated[int | None, typer.Option(min=1, max=4096, help="With --address: sequences at once "
                                                                      "(default: one per CPU).")] = None,
) -> None:
    """The paper's ablation (Baseline, +CMC, +ALT, +CLS, +DDCF, and GOG) on simulated sequences."""
    from crowdtrack.cli.evaluate import check_json
    from crowdtrack.io.outputs import check_owned_outputs, make_output_folder, write_whole
    from crowdtrack.jobs.ablation import ablation, markdown

    check_owned_outputs(out, "--out", ("ablation.md", "ablation.json"), overwrite=overwrite, beside=())
    check_json(json_out, {"--data": data})
    from crowdtrack.track.lag import lag_frames

    lag_frames(lag, 25.0)  # refuses a bad --lag before any work
    from crowdtrack.jobs._ray import Cluster

    if workers is not None and address is None:
        raise ConfigError("--workers", "sets the Ray workers of --address; give --address local to use this machine")
    report = ablation(data, progress=lambda name: typer.echo(f"running {name}", err=True),
                      remove_duplicates=remove_duplicates, lag_s=lag,
                      cluster=Cluster(address, workers) if address is not None else None)
    make_output_folder(out)
    text = markdown(report)
    write_whole(out / "ablation.md", text)
    typer.echo(text)
    write_json(out / "ablation.json", report)
    if json_out is not None:
        write_json(json_out, report)
