"""The two telemetry types: :class:`Telemetry` as the file gave it, :class:`FrameTelemetry` per video frame.

Every reader turns its format into a :class:`Telemetry`, whose ``__post_init__`` refuses what no
format may contain (NaN, time that does not move forward, positions off the globe), naming the file
and the line, so that these rules are written once. The altitude rule is separate
(:func:`check_altitude_range`): a flight log has rows on the ground before take-off, so its
altitudes can only be checked on the samples a video actually uses (:func:`~.align.align` does).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from datetime import datetime
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError

#: Every dialect a :class:`Telemetry` may come from.
DIALECTS = ("crowdtrack-csv", "upcount-gps", "dji-srt-comma", "dji-srt-bracket", "dji-srt-pry", "airdata-csv",
            "flightreader-csv")

#: Dialects whose row N is video frame N by contract (their time column is not used to align; crowdtrack's
#: must be increasing and step by the video's 1 / fps, UP-COUNT-TRACK's, whose meaning is a guess, increasing).
ONE_ROW_PER_FRAME = frozenset({"crowdtrack-csv", "upcount-gps"})

#: Highest altitude above ground accepted, m: anything above is a unit or a reference-point mistake.
MAX_ALTITUDE_M = 2000.0

_OPTIONAL = ("heading_deg", "pitch_deg", "roll_deg", "focal_mm")

#: The largest heading magnitude a file may give, degrees (ten turns): headings are read modulo 360, but
#: logs write them in [0, 360) or [-180, 180), and an unwrapped yaw stays within a few turns; a value
#: beyond this is a broken column (or a unit), not an angle.
MAX_HEADING_DEG = 3600.0


def _frozen_array(values: np.ndarray, dtype: type) -> np.ndarray:
    out = np.array(values, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class Telemetry:
    """A telemetry file as read: one entry per sample, in the file's order.

    Attributes:
        source: the file.
        dialect: one of :data:`DIALECTS`.
        time_s: (N,) seconds, strictly increasing, 0 at the first video frame (flight logs: negative
            before the recording starts).
        lat, lon: (N,) degrees WGS84.
        alt_m: (N,) height above ground, m: above the take-off point where the file gives that.
        heading_deg: (N,) camera heading clockwise from north in [0, 360) (the gimbal's yaw where the
            file has it, else the aircraft's), or None.
        pitch_deg: (N,) gimbal pitch (0 horizon, -90 nadir), or None.
        roll_deg: (N,) gimbal roll, or None.
        focal_mm: (N,) lens focal length as the file gives it (DJI ``focal_len``), or None.
        start_utc: UTC time at ``time_s == 0`` where the file gives an absolute time, else None.
        line: (N,) 1-based file line of each sample, for error messages (subtitles: the block's timecode).
        lat_resolution_deg: the coarsest step the file's digits allow (1e-4 for 4 decimals).

    Raises:
        InputError: NaN or infinite values, time not strictly increasing, latitude outside [-90, 90]
            or longitude outside [-180, 180], naming the line.
        ValueError: arrays of different lengths (a bug in a reader, not a bad file).
    """

    source: Path
    dialect: str
    time_s: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    alt_m: np.ndarray
    heading_deg: np.ndarray | None
    pitch_deg: np.ndarray | None
    roll_deg: np.ndarray | None
    focal_mm: np.ndarray | None
    start_utc: datetime | None
    line: np.ndarray
    lat_resolution_deg: float

    def __post_init__(self) -> None:
        if self.dialect not in DIALECTS:
            raise ValueError(f"dialect {self.dialect!r} is not one of {DIALECTS}")
        object.__setattr__(self, "source", Path(self.source))
        for name in ("time_s", "lat", "lon", "alt_m", *_OPTIONAL):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen_array(value, np.float64))
        object.__setattr__(self, "line", _frozen_array(self.line, np.int64))
        n = len(self.time_s)
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray) and value.shape != (n,):
                raise ValueError(f"Telemetry.{f.name}: expected shape ({n},), got {value.shape}")
        if n == 0:
            raise InputError(self.source, "no telemetry samples")
        if not self.lat_resolution_deg > 0:
            raise ValueError(f"Telemetry.lat_resolution_deg must be > 0, got {self.lat_resolution_deg}")
        self._check_values()

    def _check_values(self) -> None:
        for name in ("time_s", "lat", "lon", "alt_m", *_OPTIONAL):
            value = getattr(self, name)
            bad = np.flatnonzero(~np.isfinite(value)) if value is not None else []
            if len(bad):
                raise InputError(self.source, f"{name} is {value[bad[0]]}", line=int(self.line[bad[0]]))
        back = np.flatnonzero(np.diff(self.time_s) <= 0)
        if len(back):
            i = back[0] + 1
            raise InputError(self.source, f"time {self.time_s[i]:g} s does not come after {self.time_s[i - 1]:g} s "
                                          "(times must be strictly increasing seconds)", line=int(self.line[i]))
        for name, limit in (("lat", 90.0), ("lon", 180.0)):
            out = np.flatnonzero(np.abs(getattr(self, name)) > limit)
            if len(out):
                word = "latitude" if name == "lat" else "longitude"
                raise InputError(self.source, f"{word} {getattr(self, name)[out[0]]:g} is outside [-{limit:g}, "
                                              f"{limit:g}]", line=int(self.line[out[0]]))

    def __len__(self) -> int:
        return len(self.time_s)


def wrap_heading(source: str | Path, heading: np.ndarray | None, line: np.ndarray) -> np.ndarray | None:
    """A file's headings in [0, 360), the first one that is not finite or beyond :data:`MAX_HEADING_DEG`
    refused naming its line (wrapped first, 1e300 would pass as some angle).

    >>> wrap_heading("t.csv", np.array([-90.0, 370.0]), np.array([2, 3])).tolist()
    [270.0, 10.0]
    >>> wrap_heading("t.csv", np.array([10.0, 1e300]), np.array([2, 3]))
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: t.csv:3: heading 1e+300 degrees is not an angle (expected within +-3600)
    """
    if heading is None:
        return None
    heading = np.asarray(heading, dtype=np.float64)
    bad = np.flatnonzero(~(np.abs(heading) <= MAX_HEADING_DEG))
    if len(bad):
        raise InputError(source, f"heading {heading[bad[0]]:g} degrees is not an angle (expected within "
                                 f"+-{MAX_HEADING_DEG:g})", line=int(line[bad[0]]))
    return heading % 360.0


def check_altitude_range(tel: Telemetry, index: np.ndarray | None = None) -> None:
    """Refuse the first altitude (of the samples ``index``, default all) outside (0, 2000] m.

    A non-positive height is what a take-off point above the scene gives (a drone launched from a
    roof), or a recording that starts on the ground; above 2000 m it is feet or sea level.

    Raises:
        InputError: naming the sample's line.
    """
    idx = np.arange(len(tel)) if index is None else np.asarray(index)
    alt = tel.alt_m[idx]
    bad = np.flatnonzero((alt <= 0) | (alt > MAX_ALTITUDE_M))
    if not len(bad):
        return
    value, line = float(alt[bad[0]]), int(tel.line[idx[bad[0]]])
    if value <= 0:
        raise InputError(tel.source, f"altitude {value:g} m: altitude above ground must be positive; is rel_alt from "
                                     "a takeoff point above the scene?", line=line)
    raise InputError(tel.source, f"altitude {value:g} m is above {MAX_ALTITUDE_M:g} m: feet, or height above sea "
                                 "level rather than above ground?", line=line)


@dataclass(frozen=True, slots=True, eq=False)
class FrameTelemetry:
    """Telemetry aligned to video frames 1..F (see :func:`~.align.align`); no field is ever missing.

    Attributes:
        source, dialect: as in the :class:`Telemetry` it came from.
        frame: (F,) 1..F.
        time_s: (F,) video time of each frame, ``(frame - 1) / fps``.
        lat, lon, alt_m, heading_deg, pitch_deg, roll_deg: (F,) each; heading in [0, 360).
        start_utc: UTC time of frame 1, or None.
        assumed: names of the fields that were not in the file and came from options or defaults.
    """

    source: Path
    dialect: str
    frame: np.ndarray
    time_s: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    alt_m: np.ndarray
    heading_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    start_utc: datetime | None
    assumed: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", _frozen_array(self.frame, np.int64))
        n = len(self.frame)
        for name in ("time_s", "lat", "lon", "alt_m", "heading_deg", "pitch_deg", "roll_deg"):
            value = _frozen_array(getattr(self, name), np.float64)
            if value.shape != (n,):
                raise ValueError(f"FrameTelemetry.{name}: expected shape ({n},), got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"FrameTelemetry.{name}: not finite")
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.frame)
