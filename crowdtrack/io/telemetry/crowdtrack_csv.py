"""crowdtrack's own telemetry CSV, as ``crowdtrack sim`` writes it: one row per frame, full precision.

Columns ``frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg`` (``crowdtrack.sim.flight``), and
optionally ``roll_deg``. Values are Python ``repr`` floats, so nothing is lost to rounding and
:func:`~.align.align` gives them back unchanged. :func:`read_altitudes` is the altitude-only reader
the tracker has always used (it needs just ``frame`` and ``alt_m``, and keeps its messages).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry._text import csv_table, decimal_step, decode, read_bytes, to_floats
from crowdtrack.io.telemetry.model import Telemetry, check_altitude_range, wrap_heading

REQUIRED = ("frame", "time_s", "lat", "lon", "alt_m")
#: Optional columns and the :class:`Telemetry` field each fills.
OPTIONAL = {"heading_deg": "heading_deg", "gimbal_pitch_deg": "pitch_deg", "pitch_deg": "pitch_deg",
            "roll_deg": "roll_deg"}
_EXPECTED = "expected crowdtrack's frame,time_s,lat,lon,alt_m,... CSV"


def parse_crowdtrack_csv(text: str, source: Path) -> Telemetry:
    """A :class:`Telemetry` from the text of a crowdtrack telemetry CSV.

    Raises:
        InputError: a missing column, a value that is not a number, frames not numbered 1, 2, 3, ...,
            an altitude outside (0, 2000] m, and the checks of :class:`Telemetry`.

    >>> tel = parse_crowdtrack_csv("frame,time_s,lat,lon,alt_m\\n1,0.0,52.4,16.9,40.0\\n2,0.04,52.4,16.9,40.5\\n",
    ...                            Path("telemetry.csv"))
    >>> tel.dialect, tel.alt_m.tolist(), tel.heading_deg, tel.line.tolist()
    ('crowdtrack-csv', [40.0, 40.5], None, [2, 3])
    """
    header, rows, lines, columns = _columns(text, source)
    latlon = (header.index("lat"), header.index("lon"))
    _check_frames(source, columns["frame"], lines)
    extra = {field: columns[name] for name, field in OPTIONAL.items() if name in columns}
    heading = extra.get("heading_deg")
    tel = Telemetry(source, "crowdtrack-csv", columns["time_s"] - columns["time_s"][0], columns["lat"],
                    columns["lon"], columns["alt_m"], wrap_heading(source, heading, lines),
                    extra.get("pitch_deg"), extra.get("roll_deg"), None, None, lines,
                    decimal_step([row[i] for row in rows for i in latlon]))
    check_altitude_range(tel)
    return tel


def _columns(text: str, source: Path) -> tuple[list[str], list[list[str]], np.ndarray, dict[str, np.ndarray]]:
    """The header, the data rows, each row's line, and the numeric columns this module knows (the
    required ones checked)."""
    header, rows, lines = csv_table(text, source)
    for name in REQUIRED:
        if name not in header:
            raise InputError(source, f"no {name!r} column ({_EXPECTED})", line=1)
    if not rows:
        raise InputError(source, "no rows")
    wanted = [name for name in (*REQUIRED, *OPTIONAL) if name in header]
    columns = {name: to_floats([row[header.index(name)] for row in rows], lines, source, f"column {name!r}")
               for name in wanted}
    return header, rows, lines, columns


def _check_frames(source: Path, frame: np.ndarray, lines: np.ndarray) -> None:
    wrong = np.flatnonzero(frame != np.arange(1, len(frame) + 1))
    if len(wrong):
        raise InputError(source, "frames must be numbered 1, 2, 3, ... one row each", line=int(lines[wrong[0]]))


def read_altitudes(path: str | Path, num_frames: int | None = None) -> np.ndarray:
    """(F,) altitude above ground of frames 1..F, m, from a crowdtrack telemetry CSV.

    Only ``frame`` and ``alt_m`` are needed; more rows than ``num_frames`` are allowed (the tracker
    reads what it needs).

    Raises:
        InputError: a missing file, no ``alt_m`` or ``frame`` column, values that are not positive
            numbers, frames out of order, or fewer rows than ``num_frames``.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "telemetry.csv"
    ...     _ = path.write_text("frame,alt_m\\n1,40.0\\n2,40.5\\n")
    ...     read_altitudes(path).tolist()
    [40.0, 40.5]
    """
    path = Path(path)
    text = decode(read_bytes(path))
    try:
        header, rows, lines = csv_table(text, path) if text.strip() else ([], [], np.zeros(0, np.int64))
    except InputError as err:  # a row of the wrong length: what np.loadtxt called "not numbers" before
        raise InputError(path, f"not numbers ({err.problem})", line=err.line) from None
    for column in ("frame", "alt_m"):
        if column not in header:
            raise InputError(path, f"no {column!r} column ({_EXPECTED})")
    if not rows:
        raise InputError(path, "no rows")
    try:
        frame_v, alt_v = (np.array([row[header.index(name)] for row in rows], dtype=np.float64)
                          for name in ("frame", "alt_m"))
    except ValueError as err:
        raise InputError(path, f"not numbers ({err})") from None
    _check_positive(path, alt_v, lines)
    _check_frames(path, frame_v, lines)
    if num_frames is not None and len(alt_v) < num_frames:
        raise InputError(path, f"{len(alt_v)} rows for {num_frames} frames")
    return alt_v


def check_altitudes(path: str | Path, values: np.ndarray, first_line: int) -> None:
    """Refuse the first altitude that is not a positive number of metres, naming its line
    (``first_line``: the file's line of ``values[0]``).

    Raises:
        InputError: at the first bad value.

    >>> check_altitudes("alt.txt", np.array([50.0, -3.0]), first_line=1)
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: alt.txt:2: altitude must be a positive number of metres, got -3.0
    """
    _check_positive(path, np.asarray(values, dtype=float), np.arange(len(values)) + first_line)


def _check_positive(path: str | Path, values: np.ndarray, lines: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(values) | (values <= 0))
    if len(bad):
        raise InputError(path, f"altitude must be a positive number of metres, got {values[bad[0]]}",
                         line=int(lines[bad[0]]))
