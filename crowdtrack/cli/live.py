"""``crowdtrack serve``: the live page for a run folder that another ``crowdtrack track`` writes."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.cli._common import stop_on_sigint, warn


def serve_command(
    folder: Annotated[Path, typer.Argument(help="The run folder (--out of crowdtrack track), being written or done.")],
    serve: Annotated[str, typer.Option(metavar="[HOST:]PORT", help="Where to listen (host default 127.0.0.1; another "
                                                                   "address needs a token).")] = "127.0.0.1:8000",
    token: Annotated[str | None, typer.Option(help="The token every request must carry (?token= or Authorization: "
                                                   "Bearer); default: none on 127.0.0.1, a new one elsewhere.")
                     ] = None,
    telemetry: Annotated[Path | None, typer.Option(help="The flight's telemetry, to put the people on the map.")
                         ] = None,
    camera: Annotated[Path | None, typer.Option(help="Camera JSON (default: camera.json in or beside the run's "
                                                     "source).")] = None,
    hfov: Annotated[float | None, typer.Option(help="Horizontal field of view, degrees, without a camera file.")
                    ] = None,
    lines: Annotated[Path | None, typer.Option(help="Counting lines and zones with their alert thresholds.")] = None,
    alert_webhook: Annotated[str | None, typer.Option(help="POST every alert as JSON to this http(s) URL.")] = None,
    linger: Annotated[float, typer.Option(help="Keep serving this many seconds after the run is finished.")] = 0.0,
) -> None:
    """Serve the live page of a tracking run from its folder: counts, map and alerts from tracks.txt and
    summary.json as they grow (the settled tracks, lag_s behind; no picture). Ends when the run is
    finished (and --linger has passed), or on Ctrl-C."""
    from types import SimpleNamespace

    from crowdtrack.cli.geo import geo_options
    from crowdtrack.jobs.live import LiveRequest, parse_serve, plan_live
    from crowdtrack.jobs.live_folder import check_run_folder, read_summary, serve_folder
    from crowdtrack.jobs.track_video import GeoRequest, why_not_mapped

    host, port = parse_serve(serve)
    request = LiveRequest(host, port, token=token, linger_s=linger, webhook=alert_webhook)
    check_run_folder(folder)
    options = geo_options(telemetry_offset=0.0, heading=None, hfov=hfov)
    geo = GeoRequest(camera, options, lines, report=False)
    waited = False
    with stop_on_sigint() as stop:
        while (summary := read_summary(folder / "summary.json")) is None:
            if not waited:
                typer.echo(f"waiting for {folder / 'summary.json'} (the run's first write)")
                waited = True
            if stop():
                return
            time.sleep(0.25)
        source = str(summary.get("source_path") or summary.get("source") or "")
        facts = SimpleNamespace(frame_count=int((summary.get("decoding") or {}).get("frames_claimed") or 0),
                                fps=float(summary.get("source_fps") or 25.0), live=False,
                                size=tuple(summary["frame_size"]) if summary.get("frame_size") else None,
                                name=str(summary.get("source") or folder.name))
        unmapped = why_not_mapped(source, telemetry, geo) if telemetry is not None else None
        if unmapped:
            warn(f"{unmapped}: the people will not be put on the map")
        plan = plan_live(request, source, facts, telemetry, geo, unmapped, typer.echo)
        done = serve_folder(plan, folder, typer.echo, stop=stop)
    if done is not None:
        typer.echo(f"{done.get('frames', 0)} frames, {done.get('unique_count', 0)} people counted"
                   + ("" if done.get("finished") else " (the run is not finished)"))
