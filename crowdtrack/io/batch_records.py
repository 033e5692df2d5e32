"""A batch's own files beside its sources' results: one record per source, and a log of attempts.

``DIR/.batch/<source>.json`` is written (whole, by a rename) by the worker that tracked the
source, after ``crowdtrack track``'s files in ``DIR/<source>/`` are complete: its presence with
``status: done`` is what marks the source complete, so a worker killed half way leaves no record
and the source is tracked again, and a finished source is never tracked twice (a retry that finds
the record returns it). ``DIR/.batch/events.jsonl`` gets one line per attempt's start and end
(appended, each line whole: a line of a few hundred bytes is one ``write`` of an ``O_APPEND``
file), which is how one can check afterwards that every source completed exactly once.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from crowdtrack.config import parse_json, read_text
from crowdtrack.errors import InputError
from crowdtrack.io.outputs import write_json

#: The batch's own folder under ``--out`` (a source name never starts with a dot).
RECORDS = ".batch"
#: The attempts' log in :data:`RECORDS`.
EVENTS = "events.jsonl"


def record_path(out: str | Path, name: str) -> Path:
    """Where the record of source ``name`` of the batch in ``out`` goes."""
    return Path(out) / RECORDS / f"{name}.json"


def read_record(out: str | Path, name: str) -> dict | None:
    """The record of a source (None: none, or one that is not a whole JSON object)."""
    path = record_path(out, name)
    if not path.is_file():
        return None
    try:
        doc = parse_json(read_text(path, "batch record"), path)
    except InputError:
        return None  # a damaged record is no record: the source is tracked again
    return doc if isinstance(doc, dict) else None


def write_record(out: str | Path, name: str, record: dict) -> Path:
    """Write a source's record whole (the last thing a source's task does)."""
    path = record_path(out, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_json(path, record)


def append_event(out: str | Path, event: dict) -> None:
    """Append one line to the batch's log of attempts."""
    path = Path(out) / RECORDS / EVENTS
    path.parent.mkdir(parents=True, exist_ok=True)
    line = (json.dumps(event, separators=(",", ":")) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)


def read_events(out: str | Path) -> list[dict]:
    """Every line of the batch's log of attempts, in order."""
    path = Path(out) / RECORDS / EVENTS
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


__all__ = ["EVENTS", "RECORDS", "append_event", "read_events", "read_record", "record_path", "write_record"]
