"""What the commands share: writing a JSON result, option parsers, and the progress bar."""

from __future__ import annotations

import json
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.errors import ConfigError

#: The training commands' data options (the MOT layout ``crowdtrack sim --images`` writes).
TrainingData = Annotated[Path, typer.Option("--data", help="Training sequences: <seq>/img1/*.jpg with "
                                                           "<seq>/gt/gt.txt.")]
HeldOut = Annotated[Path | None, typer.Option("--val", help="Validation sequences, same layout (default: the last "
                                                            "sequence of --data, held out).")]
Seed = Annotated[int, typer.Option(min=0, help="Random seed (>= 0): the same seed gives the same files.")]
Settings = Annotated[list[str] | None, typer.Option(
    "--set", metavar="NAME=VALUE",
    help="Change one setting of the tracker preset (repeatable), e.g. --set gate.radius_px=12 "
         "(the fields of crowdtrack.track.config.TrackerConfig, dotted for the nested groups).")]


@contextmanager
def stop_on_sigint() -> Iterator[Callable[[], bool]]:
    """Inside the block, the first Ctrl-C (SIGINT) asks a run to stop at its next frame boundary, where
    it saves a checkpoint (the callable yielded says whether it was asked); a second one interrupts
    at once. Outside the main thread (where signals cannot be caught) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    asked = [False]

    def ask(signum: int, frame: object) -> None:
        if asked[0]:
            raise KeyboardInterrupt
        asked[0] = True

    previous = signal.signal(signal.SIGINT, ask)
    try:
        yield lambda: asked[0]
    finally:
        signal.signal(signal.SIGINT, previous)


def warn(message: str) -> None:
    """``crowdtrack: warning: <message>`` on one line on stderr: something the user must know about a
    run that still did its work (a video that decoded short)."""
    typer.echo(f"crowdtrack: warning: {' '.join(str(message).split())}", err=True)


def write_json(path: Path, doc: object) -> None:
    """Write ``doc`` as JSON (whole or not at all) and say so."""
    from crowdtrack.io.outputs import write_json as write_whole

    write_whole(path, doc)
    typer.echo(f"wrote {path}")


def frame_size(text: str) -> tuple[int, int]:
    """``1920x1080`` -> (1920, 1080).

    >>> frame_size("1920x1080")
    (1920, 1080)
    """
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and 0 < int(p) <= 100_000 for p in parts):
        raise ConfigError("--frame-size", f"expected WIDTHxHEIGHT in pixels like 1920x1080, got {text!r}")
    return int(parts[0]), int(parts[1])


def dumps(doc: object) -> str:
    """Compact JSON for a one-line report."""
    return json.dumps(doc, separators=(",", ":"))
