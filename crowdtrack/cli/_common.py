"""What the commands share: writing a JSON result, option parsers, and the progress bar."""

from __future__ import annotations

import json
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
