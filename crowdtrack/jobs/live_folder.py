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
from crowdtrack.io.mot import parse_mot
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
        self.lines = 0  # complete lines read so far, to name a bad one by its line in the file
        self.rows: dict[int, list[tuple[int, float, float, float, bool]]] = {}

    def read(self) -> None:
        """Take what was appended (a partial last line waits for its end).

        Raises:
            InputError: a complete line the MOT reader refuses (naming its line), or rows out of
                frame order: the file is not one a run writes.
        """
        if not self.path.is_file():
            return
        with open(self.path, "rb") as fh:
            if fh.seek(0, 2) < self.offset:  # the file was replaced (a run started again): from the start
                self.offset, self.rest, self.rows, self.lines = 0, b"", {}, 0
            fh.seek(self.offset)
            data = fh.read()
        self.offset += len(data)
        complete, end, self.rest = (self.rest + data).rpartition(b"\n")
        if not end:  # no line complete yet
            return
        first = self.lines + 1
        self.lines += complete.count(b"\n") + 1
        table = parse_mot(complete + b"\n", self.path, first_line=first)
        lines = [ln.replace(b",", b" ").split() for ln in complete.split(b"\n") if ln.strip()]
        if [int(float(f[0])) for f in lines] != table.frame.tolist():  # read_mot put them in frame order
            raise InputError(self.path, "rows are not in frame order: not a tracks file a run writes")
        xy = table.xy
        for k, fields in enumerate(lines):  # visibility 0: shown coasting at its prediction
            coasting = len(fields) > 8 and float(fields[8]) == 0
            self.rows.setdefault(int(table.frame[k]), []).append(
                (int(table.id[k]), float(xy[k, 0]), float(xy[k, 1]), float(table.conf[k]), coasting))

    def take(self, frame: int) -> TrackedPoints:
        """Frame ``frame``'s tracks (forgotten here once taken)."""
        rows = self.rows.pop(frame, [])
        return TrackedPoints(frame, np.array([r[0] for r in rows], np.int64),
                             np.array([[r[1], r[2]] for r in rows], float).reshape(-1, 2),
                             np.array([r[3] for r in rows], float), np.array([r[4] for r in rows], bool))


def read_summary(path: Path) -> dict | None:
    """``summary.json`` as written so far (None while there is none).

    A run replaces it whole, by a rename, so one that is there but does not read as a JSON object
    with a whole ``frames`` is never a run still starting: it is refused, not waited for.

    Raises:
        InputError: naming the file, when it is not such a summary.
    """
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(path, f"not a run's summary (it is written whole, so it is damaged): {_said(err)}") from None
    if not isinstance(doc, dict):
        raise InputError(path, f"not a run's summary: a JSON object is expected, got {type(doc).__name__}")
    frames = doc.get("frames", 0)
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
        raise InputError(path, f"not a run's summary: 'frames' must be a whole number >= 0, got {frames!r:.40}")
    return doc


def _said(err: Exception) -> str:
    """One line of what reading the summary failed on."""
    if isinstance(err, json.JSONDecodeError):
        return f"{err.msg} at line {err.lineno} column {err.colno}"
    return " ".join(str(err).split())[:120]


def check_run_folder(folder: Path) -> None:
    """Refuse a folder that is not there, a damaged summary.json or a tracks.txt whose complete lines
    the MOT reader refuses (a run folder without its summary yet is waited for)."""
    if not folder.is_dir():
        raise InputError(folder, "no such run folder (the --out of a crowdtrack track run)")
    read_summary(folder / "summary.json")
    TrackTail(folder / "tracks.txt").read()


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
