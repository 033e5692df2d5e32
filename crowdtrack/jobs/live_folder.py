"""``crowdtrack serve DIR``: the live page for a run folder that another process writes.

A ``crowdtrack track`` started without ``--serve`` (on another terminal, by a service) still writes
``tracks.txt`` frame by frame and ``summary.json`` at least once a second, its ``frames`` the last
frame complete in ``tracks.txt``. :func:`watch_folder` follows both (it reads only what was
appended) and feeds each newly complete frame to the same :class:`~crowdtrack.jobs.live.LiveMonitor`
as ``--serve`` does: counts, map (with ``--telemetry``), zone and line alerts (``alerts.jsonl`` in
the folder). What it cannot show is the picture (the frames are not in the folder) and the
provisional tracks: the file holds the settled tracks, ``lag_s`` (2 s) behind the tracker.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.jobs.live import LiveMonitor, LivePlan, LiveSession
from crowdtrack.types import TrackedPoints

#: How often the folder is looked at, s.
POLL_S = 0.25


class TrackTail:
    """The rows appended to a ``tracks.txt`` since the last read, grouped by frame."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.rest = b""
        self.rows: dict[int, list[tuple[int, float, float, float, bool]]] = {}

    def read(self) -> None:
        """Take what was appended (a partial last line waits for its end)."""
        if not self.path.is_file():
            return
        with open(self.path, "rb") as fh:
            if fh.seek(0, 2) < self.offset:  # the file was replaced (a run started again): from the start
                self.offset, self.rest, self.rows = 0, b"", {}
            fh.seek(self.offset)
            data = fh.read()
        self.offset += len(data)
        lines = (self.rest + data).split(b"\n")
        self.rest = lines.pop()
        for line in lines:
            parts = line.split(b",")
            if len(parts) < 9:
                continue
            frame, tid = int(parts[0]), int(parts[1])
            x, y, w, h, conf = (float(v) for v in parts[2:7])
            self.rows.setdefault(frame, []).append((tid, x + w / 2, y + h / 2, conf, parts[8].strip() == b"0"))

    def take(self, frame: int) -> TrackedPoints:
        """Frame ``frame``'s tracks (forgotten here once taken)."""
        rows = self.rows.pop(frame, [])
        return TrackedPoints(frame, np.array([r[0] for r in rows], np.int64),
                             np.array([[r[1], r[2]] for r in rows], float).reshape(-1, 2),
                             np.array([r[3] for r in rows], float), np.array([r[4] for r in rows], bool))


def read_summary(path: Path) -> dict | None:
    """``summary.json`` as written so far (None while there is none; it is replaced whole, by a rename)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) else None


def check_run_folder(folder: Path) -> None:
    """Refuse a folder that is not there (a run folder without its summary yet is waited for)."""
    if not folder.is_dir():
        raise InputError(folder, "no such run folder (the --out of a crowdtrack track run)")


def watch_folder(folder: Path, monitor: LiveMonitor, *, stop: Callable[[], bool] | None = None,
                 until_finished: bool = True) -> dict | None:
    """Feed the monitor every frame the run in ``folder`` completes, until the run is finished (or
    ``stop`` says so); returns the last summary read."""
    tail = TrackTail(folder / "tracks.txt")
    done = 0
    summary = None
    while not (stop is not None and stop()):
        summary = read_summary(folder / "summary.json") or summary
        tail.read()
        frames = int(summary.get("frames") or 0) if summary else 0
        if frames < done:  # the run was started again (--overwrite)
            done = 0
        for frame in range(done + 1, frames + 1):
            monitor.on_frame(frame, tail.take(frame), [], None)
        done = max(done, frames)
        if summary and summary.get("finished") and until_finished and done >= frames:
            return summary
        time.sleep(POLL_S)
    return summary


def serve_folder(plan: LivePlan, folder: Path, note: Callable[[str], None],
                 stop: Callable[[], bool] | None = None) -> dict | None:
    """Serve the live page of the run in ``folder`` until it is finished (then ``linger_s`` more)."""
    session = LiveSession(plan, folder, note, stop)
    ended_well = False
    try:
        summary = watch_folder(folder, session.monitor, stop=stop)
        ended_well = summary is not None and bool(summary.get("finished"))
        return summary
    finally:
        session.close(ended_well)
