"""Flight telemetry, as far as the tracker needs it now: the altitude of every frame.

Reads crowdtrack's own CSV (``frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg``, as
``crowdtrack sim`` writes it). The other formats (DJI subtitles, UP-COUNT-TRACK's GPS files, flight
logs) and the geo-referencing that uses the rest of the columns come with issue 7.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError


def read_altitudes(path: str | Path, num_frames: int | None = None) -> np.ndarray:
    """(F,) altitude above ground of frames 1..F, m, from a crowdtrack telemetry CSV.

    Raises:
        InputError: a missing file, no ``alt_m`` or ``frame`` column, values that are not positive
            numbers, frames out of order, or fewer rows than ``num_frames``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such telemetry file")
    header = path.open().readline().strip().split(",")
    for column in ("frame", "alt_m"):
        if column not in header:
            raise InputError(path, f"no {column!r} column (expected crowdtrack's frame,time_s,lat,lon,alt_m,... CSV)")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, usecols=(header.index("frame"), header.index("alt_m")),
                           ndmin=2)
    except ValueError as err:
        raise InputError(path, f"not numbers ({err})") from None
    frame, alt = table[:, 0], table[:, 1]
    if len(frame) == 0:
        raise InputError(path, "no rows")
    check_altitudes(path, alt, first_line=2)
    if not np.array_equal(frame, np.arange(1, len(frame) + 1)):
        raise InputError(path, "frames must be numbered 1, 2, 3, ... one row each")
    if num_frames is not None and len(alt) < num_frames:
        raise InputError(path, f"{len(alt)} rows for {num_frames} frames")
    return alt


def check_altitudes(path: str | Path, values: np.ndarray, first_line: int) -> None:
    """Refuse the first altitude that is not a positive number of metres, naming its line
    (``first_line``: the file's line of ``values[0]``).

    Raises:
        InputError: at the first bad value.
    """
    bad = np.flatnonzero(~np.isfinite(values) | (values <= 0))
    if len(bad):
        raise InputError(path, f"altitude must be a positive number of metres, got {values[bad[0]]}",
                         line=int(bad[0]) + first_line)
