"""DJI subtitle telemetry (``DJI_0001.SRT``): one subtitle block per video frame (or per second).

A block is an index line, ``HH:MM:SS,mmm --> HH:MM:SS,mmm`` and text; a sample's time is the start
of its block's timecode, which is video time. The text's layout depends on the model:

* ``dji-srt-comma`` (Mini 2, Mavic Mini, Phantom 4 Pro; ``GPS (lon, lat, sats)``, LONGITUDE FIRST,
  then ``H 98.00m``, the height above take-off; no heading). The older ``GPS(lon,lat,sats)
  BAROMETER:1.9`` / ``Hb:1.9`` lines of the Mavic Pro read the same way; the Matrice 300 writes
  ``GPS(lat,lon,0.0M)``, latitude first, recognised by the ``M`` on the third value.
* ``dji-srt-bracket`` (Mini 3/4 Pro, Air 2S, Mavic 3, Avata): ``[latitude: ..] [longitude: ..]
  [rel_alt: .. abs_alt: ..]``, ``[focal_len: ..]``, gimbal angles ``[gb_yaw: .. gb_pitch: .. gb_roll:
  ..]`` on the models that log them, and a date-time line. Older firmware writes ``longtitude``,
  ``[latitude : ..]`` and ``focal_len : 240`` (24.0 mm, x10: an integer of 100 or more); the Mavic
  Air 2 once wrote radians (all positions within a milliradian of each other and inside
  [-pi/2, pi/2] x [-pi, pi], which on degrees would be the open Gulf of Guinea).
* ``dji-srt-pry`` (Phantom 4 RTK, Matrice 30): the comma layout plus ``F.PRY (pitch, roll, yaw)`` of
  the aircraft and ``G.PRY (pitch, roll, yaw)`` of the gimbal; the gimbal's angles are the camera's.

Files whose only height is ``[altitude: ..]`` (Mavic 2, Air 2: above sea level) are refused: the
height above ground cannot be had from it without the take-off point's elevation. Heights in feet
(``H 328.08ft``) are converted; blocks written before the GPS had a fix (position 0, 0) are left out.

**Time zone.** DJI writes the block's date-time as the phone's local time with no zone. It is read
as UTC (:data:`ASSUMED_ZONE`) because nothing in the file says otherwise, so ``start_utc`` is off by
the phone's UTC offset; a caller that knows the zone passes it to :func:`parse_srt` (``zone=``).

Parsing is one regular-expression pass over the whole text per field, matches assigned to blocks by
``np.searchsorted`` (Python touches each match once, never each block's fields one by one). Measured
on generated 10,000-block files on the 2-core development machine (best / median of 9): bracket
layout with gimbal angles (3.4 MB) 0.17 / 0.21 s, comma layout (1.6 MB) 0.14 / 0.18 s; up to about
twice that while other jobs load the machine.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta, tzinfo
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry._text import codepoints, decimal_step, line_at, line_starts, to_floats
from crowdtrack.io.telemetry.model import Telemetry, check_altitude_range, wrap_heading

#: The zone DJI's zone-less subtitle date-times are read in (see the module docstring).
ASSUMED_ZONE: tzinfo = UTC

_TIMECODE = re.compile(r"^[ \t]*(\d+):(\d{1,2}):(\d{1,2})[,.](\d{1,3})[ \t]*-->", re.MULTILINE)
_FONT = re.compile(r"</?font\b[^>\n]*>", re.IGNORECASE)
_V = r"([^\s\[\](),]+)"
# No leading \b: a pattern that starts with a literal is searched for with a fast literal scan, 20x faster
# over a 3 MB file; _Blocks.find drops matches glued to a preceding word instead.
_BRACKET = {
    "latitude": rf"latitude\s*:\s*{_V}",
    "longitude": rf"longt?itude\s*:\s*{_V}",
    "rel_alt": rf"rel_alt\s*:\s*{_V}",
    "altitude": rf"altitude\s*:\s*{_V}",
    "focal_len": rf"focal_len\s*:\s*{_V}",
    "gb_yaw": rf"gb_yaw\s*:\s*{_V}",
    "gb_pitch": rf"gb_pitch\s*:\s*{_V}",
    "gb_roll": rf"gb_roll\s*:\s*{_V}",
}
_GPS = r"GPS\s*\(\s*([^,()\s]+)\s*,\s*([^,()\s]+)\s*(?:,\s*([^,()\s]*)\s*)?\)"
_HEIGHTS = {"H": rf"H(?:[ \t]*[:=][ \t]*|[ \t]+){_V}", "BAROMETER": rf"BAROMETER\s*[:(]\s*{_V}",
            "Hb": rf"Hb\s*:\s*{_V}"}
_PRY = r"{}\.PRY\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)"
_DATE = re.compile(r"(?<!\d)(\d{4})[-./](\d{1,2})[-./](\d{1,2})[ T](\d{1,2}):(\d{2}):(\d{2})"
                   r"(?:[.,](\d{1,6})(?:,(\d{1,3}))?)?")
#: Unit letters and signs a number may carry (``98.00m``, ``0.3M``, ``2.7°``), stripped before conversion.
_UNIT_CHARS = "mMft°Â \t"
#: ASCII letters, digits, ``_`` and ``.``: a match right after one is part of another word.
_WORDLIKE = np.array([chr(c).isalnum() or chr(c) in "_." for c in range(128)])
#: How far into the text the layout is looked for (the first blocks tell).
_SNIFF_CHARS = 65536


@dataclass(frozen=True, slots=True)
class _Found:
    """One field in every block: the groups of its first match ((B, G) object array, None where a block
    has none), a (B,) presence mask and the (B,) file line of each match."""

    groups: np.ndarray
    present: np.ndarray
    line: np.ndarray


@dataclass(frozen=True, slots=True)
class _Blocks:
    """Where the blocks are: the text (font tags removed), block start offsets and lines, times."""

    source: Path
    text: str
    start: np.ndarray
    line: np.ndarray
    time_s: np.ndarray
    codes: np.ndarray = field(repr=False)
    line_starts: np.ndarray = field(repr=False)
    found: dict[str, _Found | None] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.start)

    def find(self, pattern: str) -> _Found | None:
        """Where ``pattern`` matches in each block; None when nothing in the file matches. A match right
        after a letter, digit, ``_`` or ``.`` does not count (``H`` in ``DH``, ``H.S``)."""
        if pattern not in self.found:
            self.found[pattern] = self._find(pattern)
        return self.found[pattern]

    def _find(self, pattern: str) -> _Found | None:
        matches = list(re.finditer(pattern, self.text))
        pos = np.fromiter((m.start() for m in matches), dtype=np.int64, count=len(matches))
        before = self.codes[np.maximum(pos - 1, 0)]
        glued = (pos > 0) & (before < 128) & _WORDLIKE[np.minimum(before, 127)]
        block = np.searchsorted(self.start, pos, side="right") - 1
        keep = np.flatnonzero(~glued & (block >= 0))
        if not len(keep):
            return None
        blocks, first = np.unique(block[keep], return_index=True)
        groups = np.full((len(self), matches[0].re.groups), None, dtype=object)
        groups[blocks] = [matches[i].groups() for i in keep[first]]
        present = np.zeros(len(self), dtype=bool)
        present[blocks] = True
        line = self.line.copy()
        line[blocks] = line_at(self.line_starts, pos[keep[first]])
        return _Found(groups, present, line)

    def require(self, pattern: str, what: str) -> _Found:
        """Like :meth:`find`, but every block must match."""
        found = self.find(pattern)
        if found is None:
            raise InputError(self.source, f"no {what} in any subtitle block")
        missing = np.flatnonzero(~found.present)
        if len(missing):
            raise InputError(self.source, f"subtitle block {missing[0] + 1} has no {what}",
                             line=int(self.line[missing[0]]))
        return found

    def numbers(self, found: _Found, column: int, what: str) -> np.ndarray:
        """(B,) floats of one group of a :meth:`require` result, a unit (m, M, ft, °) allowed after
        them; values in feet (``328.08ft``, as DJI Fly writes with imperial units) become metres."""
        raw = np.asarray(found.groups[:, column], dtype=str)
        values = to_floats(np.char.rstrip(raw, _UNIT_CHARS).tolist(), found.line, self.source, what)
        feet = np.char.endswith(np.char.lower(np.char.rstrip(raw, " \t")), "ft")
        return np.where(feet, values * 0.3048, values)


#: One group of a field's matches: (where it was found, which group).
_Column = tuple[_Found, int]
#: Heading (yaw), pitch and roll, each (B,) or None.
_Angles = tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]


def blocks(text: str, source: Path) -> _Blocks:
    """The subtitle blocks of ``text``.

    Raises:
        InputError: no ``HH:MM:SS,mmm -->`` timecode at all.
    """
    clean = _FONT.sub("", text)
    codes = list(_TIMECODE.finditer(clean))
    if not codes:
        raise InputError(source, "no subtitle timecodes (HH:MM:SS,mmm --> ...): not an SRT file")
    start = np.fromiter((m.start() for m in codes), dtype=np.int64, count=len(codes))
    hms = np.array([(m[1], m[2], m[3], m[4].ljust(3, "0")) for m in codes], dtype=np.float64)
    time_s = hms[:, 0] * 3600 + hms[:, 1] * 60 + hms[:, 2] + hms[:, 3] / 1000
    codes = codepoints(clean)
    starts = line_starts(codes)
    return _Blocks(source, clean, start, line_at(starts, start), time_s, codes, starts)


def dialect_of(text: str) -> str | None:
    """Which DJI layout ``text`` uses, None when it has none of them.

    >>> dialect_of("GPS (120.3534, 23.1201, 26), D 499.16m, H 98.00m")
    'dji-srt-comma'
    >>> dialect_of("[latitude: 69.189116] [longitude: 35.259334] [rel_alt: 1.100 abs_alt: -2.927]")
    'dji-srt-bracket'
    """
    head = text[:_SNIFF_CHARS]
    if re.search(r"[FG]\.PRY\s*\(", head):
        return "dji-srt-pry"
    if re.search(_BRACKET["latitude"], head):
        return "dji-srt-bracket"
    if re.search(_GPS, head):
        return "dji-srt-comma"
    return None


def parse_srt(text: str, source: Path, zone: tzinfo = ASSUMED_ZONE) -> Telemetry:
    """A :class:`Telemetry` from the text of a DJI subtitle file (any of the module's layouts).

    ``zone``: the time zone of the blocks' date-times (DJI writes the phone's, unmarked).

    Raises:
        InputError: no timecodes, no known layout, a block without position or height, a value that
            is not a number, heights above sea level only, an altitude outside (0, 2000] m, and the
            checks of :class:`Telemetry`.

    >>> srt = ("1\\n00:00:00,000 --> 00:00:00,033\\n"
    ...        "F/2.8, SS 1667.11, ISO 100, EV 0, DZOOM 1.000, GPS (120.3534, 23.1201, 26), D 499.16m, H 98.00m\\n\\n"
    ...        "2\\n00:00:00,033 --> 00:00:00,066\\n"
    ...        "F/2.8, SS 1667.11, ISO 100, EV 0, DZOOM 1.000, GPS (120.3535, 23.1201, 26), D 499.20m, H 98.10m\\n")
    >>> tel = parse_srt(srt, Path("DJI_0001.SRT"))
    >>> tel.dialect, tel.lat.tolist(), tel.lon.tolist(), tel.alt_m.tolist(), tel.time_s.tolist()
    ('dji-srt-comma', [23.1201, 23.1201], [120.3534, 120.3535], [98.0, 98.1], [0.0, 0.033])
    """
    b = blocks(text, source)
    dialect = dialect_of(b.text)
    if dialect is None:
        raise InputError(source, "subtitles without DJI telemetry: no GPS (...) and no [latitude: ...]")
    if dialect == "dji-srt-bracket":
        (lat_f, lat_k), (lon_f, lon_k), alt, angles, focal = _bracket(b)
    else:
        (lat_f, lat_k), (lon_f, lon_k), alt = _comma(b)
        angles, focal = (_pry(b) if dialect == "dji-srt-pry" else (None, None, None)), None
    lat, lon = b.numbers(lat_f, lat_k, "latitude"), b.numbers(lon_f, lon_k, "longitude")
    step = decimal_step([*lat_f.groups[:, lat_k], *lon_f.groups[:, lon_k]])
    if dialect == "dji-srt-bracket" and _seems_radians(lat, lon):
        lat, lon, step = np.degrees(lat), np.degrees(lon), math.degrees(step)
    heading = wrap_heading(source, angles[0], b.line)
    fix = _with_fix(source, lat, lon, b.line)
    columns = [None if c is None else c[fix] for c in (alt, heading, angles[1], angles[2], focal)]
    tel = Telemetry(source, dialect, b.time_s[fix], lat[fix], lon[fix], *columns, _start_utc(b, zone), b.line[fix],
                    step)
    check_altitude_range(tel)
    return tel


def _with_fix(source: Path, lat: np.ndarray, lon: np.ndarray, line: np.ndarray) -> np.ndarray:
    """(B,) True for the blocks with a GPS fix: DJI writes 0, 0 until it has one (interpolation between
    the blocks kept bridges the gap; a video whose frames all fall before the first fix is refused
    when aligned).

    Raises:
        InputError: when no block has a fix.
    """
    fix = (lat != 0.0) | (lon != 0.0)
    if not fix.any():
        raise InputError(source, "no GPS fix in any subtitle block (all positions are 0, 0)", line=int(line[0]))
    return fix


def _bracket(b: _Blocks) -> tuple[_Column, _Column, np.ndarray, _Angles, np.ndarray | None]:
    lat = b.require(_BRACKET["latitude"], "latitude"), 0
    lon = b.require(_BRACKET["longitude"], "longitude"), 0
    if b.find(_BRACKET["rel_alt"]) is None and b.find(_BRACKET["altitude"]) is not None:
        raise InputError(b.source, "these subtitles give only [altitude: ...], above sea level, not rel_alt (above "
                                   "take-off); use the flight log (AirData or FlightReader CSV) instead")
    alt = b.numbers(b.require(_BRACKET["rel_alt"], "rel_alt (height above take-off)"), 0, "rel_alt")
    yaw, pitch, roll = (b.numbers(b.require(_BRACKET[key], key), 0, key) if b.find(_BRACKET[key]) else None
                        for key in ("gb_yaw", "gb_pitch", "gb_roll"))
    focal = None
    if b.find(_BRACKET["focal_len"]) is not None:
        found = b.require(_BRACKET["focal_len"], "focal_len")
        focal = b.numbers(found, 0, "focal_len")
        legacy = np.array(["." not in v for v in found.groups[:, 0]]) & (focal >= 100)  # 240 for 24.0 mm
        focal = np.where(legacy, focal / 10, focal)
    return lat, lon, alt, (yaw, pitch, roll), focal


def _comma(b: _Blocks) -> tuple[_Column, _Column, np.ndarray]:
    gps = b.require(_GPS, "GPS (...)")
    third = gps.groups[0, 2] or ""
    lat_first = third.upper().endswith("M")  # Matrice 300: GPS(lat,lon,0.0M); the others: GPS (lon, lat, sats)
    lat, lon = ((gps, 0), (gps, 1)) if lat_first else ((gps, 1), (gps, 0))
    for key, pattern in _HEIGHTS.items():
        if b.find(pattern) is not None:
            return lat, lon, b.numbers(b.require(pattern, f"height ({key})"), 0, f"height ({key})")
    raise InputError(b.source, "no height above take-off (H ...m, BAROMETER or Hb) in any subtitle block")


def _pry(b: _Blocks) -> _Angles:
    """Heading, pitch and roll: the gimbal's (G.PRY) where logged, else only the aircraft's yaw (F.PRY)."""
    if b.find(_PRY.format("G")) is not None:
        g = b.require(_PRY.format("G"), "G.PRY (...)")
        pitch, roll, yaw = (b.numbers(g, k, f"G.PRY {name}") for k, name in enumerate(("pitch", "roll", "yaw")))
        return yaw, pitch, roll
    f = b.require(_PRY.format("F"), "F.PRY (...)")
    return b.numbers(f, 2, "F.PRY yaw"), None, None


def _seems_radians(lat: np.ndarray, lon: np.ndarray) -> bool:
    """The Mavic Air 2 firmware bug that wrote radians (see the module docstring)."""
    small = bool(np.all(np.abs(lat) <= math.pi / 2) and np.all(np.abs(lon) <= math.pi))
    tight = np.ptp(lat) < 1e-3 and np.ptp(lon) < 1e-3
    return small and tight and bool(np.any(lat != 0) or np.any(lon != 0))


def _start_utc(b: _Blocks, zone: tzinfo) -> datetime | None:
    """UTC at video time 0, from the first block's date-time (in ``zone``: see the module).

    Every block's date-time is checked, not only the first's: a file whose clock is garbled part-way
    is damaged there, and its positions may be too. Each block is searched on its own (the date-time
    is in its first lines, so this reads a tenth of the text a search of the whole would).

    Raises:
        InputError: the first date-time that is not one (month 13, hour 25, ...), naming its line.
    """
    ends = [*b.start[1:].tolist(), len(b.text)]
    first: tuple[datetime, int] | None = None
    for k, (begin, end) in enumerate(zip(b.start.tolist(), ends, strict=True)):
        match = _DATE.search(b.text, begin, end)
        if match is not None:
            when = _date_time(b, match, zone)
            first = first or (when, k)
    if first is None:
        return None
    when, k = first
    return when.astimezone(UTC) - timedelta(seconds=float(b.time_s[k]))


def _date_time(b: _Blocks, match: re.Match[str], zone: tzinfo) -> datetime:
    """The date-time of one ``_DATE`` match, an impossible one refused naming its line."""
    year, month, day, hour, minute, second, frac, extra = match.groups()
    micro = int((frac or "0").ljust(6, "0")[:6])
    if frac is not None and len(frac) == 3 and extra is not None:
        micro += int(extra.ljust(3, "0"))  # "40,774,808": 40 s, 774 ms and 808 us
    try:
        return datetime(int(year), int(month), int(day), int(hour), int(minute), int(second), micro, tzinfo=zone)
    except ValueError:
        line = int(line_at(b.line_starts, [match.start()])[0])
        raise InputError(b.source, f"{match.group(0)!r} is not a valid date-time", line=line) from None
