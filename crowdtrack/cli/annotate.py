"""``crowdtrack annotate``: click the heads on a few frames of a video in the browser, saved as training data."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def annotate_command(
    video: Annotated[Path, typer.Argument(help="A video file or a folder of numbered frames.")],
    out: Annotated[Path, typer.Option(help="Training folder: saves go to <out>/<video stem>/ (img1/*.jpg, "
                                           "gt/gt.txt, seqinfo.ini, frames.json).")],
    frames: Annotated[int, typer.Option(help="Frames to annotate, spread evenly over the video.")] = 10,
    weights: Annotated[Path | None, typer.Option(help="Localiser that pre-fills the points: ours (crowdtrack train "
                                                      "localiser) or the authors' (default: the shipped "
                                                      "DOT-lite).")] = None,
    port: Annotated[int, typer.Option(help="Port on 127.0.0.1 (0: any free port).")] = 0,
    serve: Annotated[bool, typer.Option("--serve/--no-serve", help="Serve the page (Save writes the files), or "
                                                                   "write <out>/<video stem>/annotate.html to open "
                                                                   "from disk (Save downloads gt.txt).")] = True,
) -> None:
    """Annotate a few frames in the browser: the localiser's points to start from, a click adds a head,
    a click on a point removes it, Save writes the frames and points for crowdtrack train localiser."""
    from rich.progress import Progress

    from crowdtrack.jobs.annotate import annotate

    with Progress(transient=True) as bar:
        task = bar.add_task(f"reading and localising {frames} frames of {video.name}", total=frames)
        session = annotate(video, out, frames=frames, weights=weights, port=port, serve=serve,
                           progress=lambda done, total: bar.update(task, completed=done, total=total), log=typer.echo)
    with session:
        shown = session.frames
        typer.echo(f"{len(shown.jpegs)} frames of {shown.name} ({shown.width} x {shown.height}), points from "
                   f"{shown.prefill}")
        if session.page is not None:
            typer.echo(f"wrote {session.page}: open it in a browser; its Save downloads gt.txt, to be moved to "
                       f"{shown.folder / 'gt' / 'gt.txt'}")
            return
        typer.echo(f"annotate at {session.url}  (Save writes {shown.folder}; Ctrl+C to stop)")
        try:
            session.serve_forever()
        except KeyboardInterrupt:
            typer.echo("stopped")
