"""UP-COUNT-TRACK's ``test_gps/<seq>.txt``: ``time_s, latitude, longitude, altitude_m``, one row per frame.

No header and no documentation. The authors' reader (``up-count/uav-dot-track``
``src/utils/video_reader.py``) loads it with ``np.loadtxt(..., delimiter=',').reshape(-1, 4)``,
asserts one row per video frame and takes the 4th column as the altitude; the column order is the
one a third-party UP-COUNT-TRACK toolset uses, and agrees with the paper's 28.9-100.7 m. The camera
is a DJI Mini 2, so the altitude is above the take-off point and the file has no heading or gimbal
pitch: :func:`~.align.align` needs ``heading_deg`` and assumes nadir. Positions come from the Mini 2's
subtitles at 4 decimals (11 m), so alignment smooths them by default.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry._text import decimal_step, to_floats
from crowdtrack.io.telemetry.model import Telemetry, check_altitude_range

COLUMNS = ("time_s", "latitude", "longitude", "altitude_m")


def split_rows(text: str) -> tuple[list[list[str]], np.ndarray]:
    """The comma-separated fields of each line that is neither blank nor a ``#`` comment, and its line."""
    rows, lines = [], []
    for number, line in enumerate(text.split("\n"), start=1):
        stripped = line.split("#", 1)[0].strip()
        if stripped:
            rows.append([field.strip() for field in stripped.split(",")])
            lines.append(number)
    return rows, np.asarray(lines, dtype=np.int64)


def parse_upcount(text: str, source: Path) -> Telemetry:
    """A :class:`Telemetry` from the text of an UP-COUNT-TRACK GPS file.

    Raises:
        InputError: a row without exactly 4 values, a value that is not a number, a time column that
            does not increase strictly, an altitude outside (0, 2000] m, and the checks of :class:`Telemetry`.

    >>> tel = parse_upcount("0.000,52.4064,16.9252,60.10\\n0.033,52.4064,16.9253,60.20\\n", Path("seq.txt"))
    >>> tel.lon.tolist(), tel.alt_m.tolist(), tel.lat_resolution_deg, tel.heading_deg
    ([16.9252, 16.9253], [60.1, 60.2], 0.0001, None)
    """
    rows, lines = split_rows(text)
    wrong = [i for i, row in enumerate(rows) if len(row) != 4]
    if wrong:
        raise InputError(source, f"{len(rows[wrong[0]])} values; UP-COUNT-TRACK GPS rows have 4: "
                                 f"{', '.join(COLUMNS)}", line=int(lines[wrong[0]]))
    time, lat, lon, alt = (to_floats([row[k] for row in rows], lines, source, COLUMNS[k]) for k in range(4))
    back = np.flatnonzero(np.diff(time) <= 0)
    if len(back):
        i = back[0] + 1
        raise InputError(source, f"the first column must be time in seconds, increasing strictly: {time[i]:g} "
                                 f"follows {time[i - 1]:g}", line=int(lines[i]))
    tel = Telemetry(source, "upcount-gps", time - time[0], lat, lon, alt, None, None, None, None, None, lines,
                    decimal_step([row[k] for row in rows for k in (1, 2)]))
    check_altitude_range(tel)
    return tel
