"""Flight-log CSVs: AirData's export and FlightReader / TXTlogToCSVtool / PhantomHelp's.

A flight log runs from power-on to landing at about 10 Hz; the video is a stretch of it. Time 0 is
the first ``isVideo`` 0 -> 1 edge (the first row when the column is absent or always 1), so rows
before the recording have negative times: they stay, because interpolation near the start needs
them. For a later recording in the same log, pass its start as ``align(..., offset_s=...)``.

Columns are found by name, the unit taken from the name's suffix (``height_above_takeoff(feet)``,
``OSD.height [m]``; feet become metres). The heading is the gimbal's (``gimbal_heading``,
``GIMBAL.yaw``) where the log has it, else the aircraft's (``compass_heading``, ``OSD.yaw``).

* AirData: ``time(millisecond)``, ``datetime(utc)`` (whole seconds, so ``start_utc`` is good to 1 s),
  ``latitude``, ``longitude``, ``height_above_takeoff(feet|meters)``, ``compass_heading(degrees)``,
  ``gimbal_heading/pitch/roll(degrees)``, ``isVideo``.
* FlightReader: ``CUSTOM.updateTime`` (``%Y/%m/%d %H:%M:%S.%f``, read as UTC unless its unit says
  ``[local]``, then ``start_utc`` is None), ``OSD.latitude``, ``OSD.longitude``, ``OSD.height [m|ft]``,
  ``OSD.yaw``, ``GIMBAL.pitch/yaw/roll``, ``CUSTOM.isVideo``; an Excel ``sep=,`` first line is skipped.

Read with the ``csv`` module, one Python step per row; the columns are then converted in one
vectorised step each: 10,000 rows of a 40-column AirData export (2.2 MB) take 0.11 s.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry._text import csv_table, decimal_step, to_floats
from crowdtrack.io.telemetry.model import Telemetry, wrap_heading

FEET_M = 0.3048
_UNITS_M = {"feet": FEET_M, "foot": FEET_M, "ft": FEET_M, "meters": 1.0, "metres": 1.0, "meter": 1.0, "m": 1.0}
_TICKS_PER_S = {"millisecond": 1000.0, "milliseconds": 1000.0, "ms": 1000.0, "second": 1.0, "seconds": 1.0, "s": 1.0}
_NAME = re.compile(r"\s*(.*?)\s*(?:[(\[]\s*([^)\]]*?)\s*[)\]])?\s*")
_TRUE = ("1", "true", "yes", "recording")


@dataclass(frozen=True, slots=True)
class _Layout:
    """Column names (lower-case, without their unit) of one exporter."""

    dialect: str
    time: str
    latitude: str
    longitude: str
    height: str
    headings: tuple[str, ...]
    pitch: str
    roll: str
    is_video: str


AIRDATA = _Layout("airdata-csv", "time", "latitude", "longitude", "height_above_takeoff",
                  ("gimbal_heading", "compass_heading"), "gimbal_pitch", "gimbal_roll", "isvideo")
FLIGHTREADER = _Layout("flightreader-csv", "custom.updatetime", "osd.latitude", "osd.longitude", "osd.height",
                       ("gimbal.yaw", "osd.yaw"), "gimbal.pitch", "gimbal.roll", "custom.isvideo")


class _Table:
    """A flight log's columns by unit-less lower-case name, with each row's line."""

    def __init__(self, text: str, source: Path) -> None:
        skip = 1 if text.lstrip().lower().startswith("sep=") else 0
        header, self.rows, self.lines = csv_table(text, source, skip=skip)
        self.source = source
        self.columns: dict[str, tuple[int, str]] = {}
        for i, name in enumerate(header):
            match = _NAME.fullmatch(name)
            base, unit = (match.group(1), match.group(2) or "") if match else (name, "")
            self.columns.setdefault(base.lower(), (i, unit.lower()))
        self.header = header
        if not self.rows:
            raise InputError(source, "no rows")

    def has(self, name: str) -> bool:
        """Whether the log has the column and at least one of its cells is not empty."""
        if name not in self.columns:
            return False
        i = self.columns[name][0]
        return any(row[i].strip() for row in self.rows)

    def strings(self, name: str) -> list[str]:
        """The cells of a column that must be there."""
        if name not in self.columns:
            raise InputError(self.source, f"no {name!r} column; is this a complete flight-log export?", line=1)
        i = self.columns[name][0]
        return [row[i] for row in self.rows]

    def unit(self, name: str) -> str:
        return self.columns[name][1]

    def numbers(self, name: str) -> np.ndarray:
        return to_floats(self.strings(name), self.lines, self.source, f"{self.header[self.columns[name][0]]!r}")

    def optional(self, name: str) -> np.ndarray | None:
        return self.numbers(name) if self.has(name) else None


def parse_airdata(text: str, source: Path) -> Telemetry:
    """A :class:`Telemetry` from an AirData CSV export.

    Raises:
        InputError: a missing column, an unknown unit, a value that is not a number, a log that never
            records video, and the checks of :class:`Telemetry`.

    >>> csv = ("time(millisecond),datetime(utc),latitude,longitude,height_above_takeoff(feet),isVideo\\n"
    ...        "0,2024-08-07 12:34:20,52.4064000,16.9252000,0.0,0\\n"
    ...        "100,2024-08-07 12:34:20,52.4064010,16.9252010,196.9,1\\n")
    >>> tel = parse_airdata(csv, Path("airdata.csv"))
    >>> tel.time_s.tolist(), tel.alt_m.round(3).tolist(), str(tel.start_utc)
    ([-0.1, 0.0], [0.0, 60.015], '2024-08-07 12:34:20+00:00')
    """
    table = _Table(text, source)
    unit = table.unit(AIRDATA.time) if AIRDATA.time in table.columns else "millisecond"
    if unit not in _TICKS_PER_S:
        raise InputError(source, f"unknown time unit {unit!r} (expected millisecond or second)", line=1)
    clock = _datetimes(table, "datetime") if table.has("datetime") else None
    return _telemetry(table, AIRDATA, table.numbers(AIRDATA.time), _TICKS_PER_S[unit], clock)


def parse_flightreader(text: str, source: Path) -> Telemetry:
    """A :class:`Telemetry` from a FlightReader / TXTlogToCSVtool / PhantomHelp CSV.

    Raises:
        InputError: as :func:`parse_airdata`, and update times that are not ``%Y/%m/%d %H:%M:%S.%f``.

    >>> csv = ("CUSTOM.updateTime,OSD.latitude,OSD.longitude,OSD.height [m],OSD.yaw,CUSTOM.isVideo\\n"
    ...        "2024/08/07 12:34:20.000,52.4064,16.9252,60.0,-90.0,0\\n"
    ...        "2024/08/07 12:34:20.100,52.4064,16.9252,60.1,-89.5,1\\n")
    >>> tel = parse_flightreader(csv, Path("log.csv"))
    >>> tel.time_s.tolist(), tel.heading_deg.tolist(), str(tel.start_utc)
    ([-0.1, 0.0], [270.0, 270.5], '2024-08-07 12:34:20.100000+00:00')
    """
    table = _Table(text, source)
    clock = _datetimes(table, FLIGHTREADER.time)
    micros = (clock - clock[0]) / np.timedelta64(1, "us")
    local = "local" in table.unit(FLIGHTREADER.time)
    return _telemetry(table, FLIGHTREADER, micros, 1e6, None if local else clock)


def _telemetry(table: _Table, layout: _Layout, ticks: np.ndarray, ticks_per_s: float, clock: np.ndarray | None
               ) -> Telemetry:
    """The :class:`Telemetry` of a log, with time 0 at the start of its first recording (``ticks``: the
    log's clock, in units of ``1 / ticks_per_s`` s; shifted before it is scaled, so 600 - 500 ms is 0.1 s)."""
    zero = _recording_start(table, layout)
    unit = table.unit(layout.height) if layout.height in table.columns else ""
    height = table.numbers(layout.height)
    if unit not in _UNITS_M:
        raise InputError(table.source, f"the height column names no known unit ({unit or 'none'}); expected feet, "
                                       "ft, meters or m in brackets", line=1)
    heading = next((table.numbers(name) for name in layout.headings if table.has(name)), None)
    start = None
    if clock is not None:
        start = datetime.fromisoformat(str(clock[zero].astype("datetime64[us]"))).replace(tzinfo=UTC)
    lat_raw, lon_raw = table.strings(layout.latitude), table.strings(layout.longitude)
    return Telemetry(table.source, layout.dialect, (ticks - ticks[zero]) / ticks_per_s, table.numbers(layout.latitude),
                     table.numbers(layout.longitude), height * _UNITS_M[unit],
                     wrap_heading(table.source, heading, table.lines), table.optional(layout.pitch),
                     table.optional(layout.roll), None, start, table.lines, decimal_step(lat_raw + lon_raw))


def _recording_start(table: _Table, layout: _Layout) -> int:
    """Row where the first recording starts: row 0 when the log begins recording (or has no column),
    else the first ``isVideo`` 0 -> 1 edge."""
    if not table.has(layout.is_video):
        return 0
    cells = np.char.lower(np.char.strip(np.asarray(table.strings(layout.is_video), dtype=str)))
    recording = np.isin(cells, _TRUE)
    if not recording.any():
        raise InputError(table.source, "isVideo is never 1: this log recorded no video (wrong log? delete the "
                                       "column to align from its first row)")
    if recording[0]:  # the log starts mid-recording: that recording is the video's
        return 0
    return int(np.flatnonzero(~recording[:-1] & recording[1:])[0] + 1)


#: A date-time as the exporters write it (after ``/`` -> ``-``): a year from 1000, no time zone.
_ISO_DATETIME = re.compile(r"[1-9]\d{3}-\d{1,2}-\d{1,2}(T\d{1,2}:\d{1,2}(:\d{1,2}(\.\d{1,9})?)?)?")


def _datetimes(table: _Table, name: str) -> np.ndarray:
    """(R,) ``datetime64[us]`` of a date-time column (``2024/08/07 12:34:20.1`` or ``2024-08-07 12:34:20``)."""
    cells = table.strings(name)
    iso = [cell.strip().replace("/", "-").replace(" ", "T", 1) for cell in cells]
    for cell, value, line in zip(cells, iso, table.lines, strict=True):
        if not _ISO_DATETIME.fullmatch(value):  # numpy would take time zones (with a warning) and "NaT"
            raise InputError(table.source, f"{name} is {cell.strip()[:40]!r}, not a date-time like "
                                           "2024/08/07 12:34:20.100", line=int(line))
    try:
        return np.array(iso, dtype="datetime64[us]")
    except ValueError:
        for cell, value, line in zip(cells, iso, table.lines, strict=True):
            try:
                datetime.fromisoformat(value)
            except ValueError:
                raise InputError(table.source, f"{name} is {cell.strip()[:40]!r}, not a date-time like "
                                               "2024/08/07 12:34:20.100", line=int(line)) from None
        raise InputError(table.source, f"{name}: not date-times like 2024/08/07 12:34:20.100") from None
