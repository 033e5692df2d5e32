"""Which telemetry format a file is, and reading it: :func:`read_telemetry`.

The format is sniffed from the text, not the file name (DJI writes ``.SRT``, UP-COUNT-TRACK
``.txt``, exporters ``.csv`` for several layouts): subtitle timecodes mean DJI SRT; otherwise the
first line is a CSV header that names its exporter, or four numbers (UP-COUNT-TRACK).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry._text import read_text
from crowdtrack.io.telemetry.crowdtrack_csv import parse_crowdtrack_csv
from crowdtrack.io.telemetry.dji_srt import parse_srt
from crowdtrack.io.telemetry.flight_log import parse_airdata, parse_flightreader
from crowdtrack.io.telemetry.model import Telemetry
from crowdtrack.io.telemetry.upcount import parse_upcount

#: ``fmt`` values of :func:`read_telemetry` and the parser of each.
FORMATS: dict[str, Callable[[str, Path], Telemetry]] = {
    "crowdtrack": parse_crowdtrack_csv,
    "upcount": parse_upcount,
    "srt": parse_srt,
    "airdata": parse_airdata,
    "flightreader": parse_flightreader,
}
#: A number as the UP-COUNT-TRACK files write them; ``nan`` too, so that a gap is reported by the
#: reader at its line rather than making the file unrecognisable.
_NUMBER = re.compile(r"\s*(?:[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|NaN)\s*")
_TIMECODE = re.compile(r"^\s*\d+:\d{1,2}:\d{1,2}[,.]\d{1,3}\s*-->", re.MULTILINE)


def sniff_file(path: str | Path) -> str | None:
    """The :data:`FORMATS` key the file at ``path`` looks like (None when none).

    Raises:
        InputError: when there is no such file, or it is not text.
    """
    return sniff(read_text(Path(path)))


def sniff(text: str) -> str | None:
    """The :data:`FORMATS` key that ``text`` looks like, None when none.

    >>> sniff("frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg\\n1,0.0,52.4,16.9,40.0,90.0,-90.0\\n")
    'crowdtrack'
    >>> sniff("0.0, 52.4064, 16.9252, 60.1\\n"), sniff("1\\n00:00:00,000 --> 00:00:00,033\\nGPS (1, 2, 3)\\n")
    ('upcount', 'srt')
    >>> sniff("name,value\\n")
    """
    if _TIMECODE.search(text[:20000]):
        return "srt"
    lines = [line for line in text.split("\n") if line.strip() and not line.lstrip().lower().startswith("sep=")]
    first = lines[0] if lines else ""
    names = {name.strip().lower() for name in first.split(",")}
    if {"frame", "alt_m"} <= names:
        return "crowdtrack"
    if any(name.startswith(("osd.latitude", "custom.updatetime")) for name in names):
        return "flightreader"
    if any(name.startswith(("time(millisecond)", "datetime(utc)", "height_above_takeoff")) for name in names):
        return "airdata"
    fields = first.split("#", 1)[0].split(",")
    if len(fields) == 4 and all(_NUMBER.fullmatch(field) for field in fields):
        return "upcount"
    return None


def read_telemetry(path: str | Path, fmt: str = "auto") -> Telemetry:
    """The telemetry in ``path``, in whichever known format it is (or the ``fmt`` forced).

    Args:
        path: crowdtrack's telemetry CSV, an UP-COUNT-TRACK GPS file, a DJI subtitle file, or an
            AirData / FlightReader flight-log CSV.
        fmt: ``"auto"`` (sniff the text), or one of ``"crowdtrack"``, ``"upcount"``, ``"srt"``,
            ``"airdata"``, ``"flightreader"``.

    Returns:
        A :class:`Telemetry`: one sample per row or subtitle block, validated.

    Raises:
        InputError: a missing or empty file, an unknown format, and every reader's own checks, each
            naming the file and, where one line is at fault, the line.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "seq.txt"
    ...     _ = path.write_text("0.0,52.4064,16.9252,60.1\\n0.04,52.4064,16.9253,60.1\\n")
    ...     tel = read_telemetry(path)
    >>> tel.dialect, len(tel)
    ('upcount-gps', 2)
    """
    path = Path(path)
    known = ", ".join(FORMATS)
    if fmt != "auto" and fmt not in FORMATS:
        raise InputError(path, f"unknown telemetry format {fmt!r}; known: auto, {known}")
    text = read_text(path)
    name = sniff(text) if fmt == "auto" else fmt
    if name is None:
        raise InputError(path, "unknown telemetry format: not crowdtrack's CSV, an UP-COUNT-TRACK GPS file, DJI "
                               f"subtitles, or an AirData or FlightReader CSV (known formats: {known})", line=1)
    return FORMATS[name](text, path)
