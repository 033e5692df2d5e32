"""The camera file: intrinsics (and, for ``crowdtrack sim`` clips, the local ENU origin) as JSON.

``crowdtrack sim`` writes ``camera.json`` beside every clip (pinhole ``fx, fy, cx, cy`` in its
pixel convention, the origin of its ground coordinates, the head height it projects). A user
describing a real drone's camera writes the image size and either the horizontal field of view
or the lens, which is all a DJI spec sheet gives::

    {"width": 3840, "height": 2160, "hfov_deg": 69.0}
    {"width": 3840, "height": 2160, "focal_mm": 4.49, "sensor_width_mm": 6.17}

Without a camera file the caller may assume a field of view; the outputs then mark it assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from crowdtrack.config import parse_json, read_text, shown
from crowdtrack.errors import ConfigError, CrowdtrackError, InputError
from crowdtrack.geo.camera import HEAD_HEIGHT_M, Intrinsics

_KNOWN_KEYS = frozenset({"model", "width", "height", "fx", "fy", "cx", "cy", "hfov_deg", "focal_mm",
                         "sensor_width_mm", "pixel_convention", "origin", "head_height_m"})


@dataclass(frozen=True, slots=True)
class CameraFile:
    """What a camera file says.

    Attributes:
        intr: the intrinsics.
        origin_lat, origin_lon: WGS84 of the local ENU origin, when the file names one (sim clips).
        head_height_m: the height the points mark above the ground.
    """

    intr: Intrinsics
    origin_lat: float | None = None
    origin_lon: float | None = None
    head_height_m: float = HEAD_HEIGHT_M


def read_camera(path: str | Path) -> CameraFile:
    """Read a camera JSON file (see the module docstring for the two layouts).

    Raises:
        InputError: a missing or unreadable file, unknown keys, no image size, neither a focal
            length in pixels, a field of view nor a lens, or values out of range.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, "camera file not found")
    doc = parse_json(read_text(path, "camera file"), path)
    if not isinstance(doc, dict):
        raise InputError(path, "expected a JSON object with width, height and hfov_deg (or fx, or focal_mm)")
    unknown = sorted(set(doc) - _KNOWN_KEYS)
    if unknown:
        raise InputError(path, f"unknown keys {unknown}; known: {sorted(_KNOWN_KEYS)}")
    try:
        head = _number(doc, "head_height_m", HEAD_HEIGHT_M)
        if not 0.0 <= head < 10.0:
            raise ConfigError("head_height_m", f"must be in [0, 10) m, got {head}")
        return CameraFile(_intrinsics(doc), *_origin(doc), head)
    except CrowdtrackError as err:
        raise InputError(path, str(err)) from None


#: The largest image side a camera file may give, px.
MAX_SIDE = 100_000


def _number(doc: dict, key: str, default: float | None = None) -> float:
    """``doc[key]`` as a finite number (JSON numbers only: text, true/false and lists are refused)."""
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {shown(value)}")
    return float(value)


def _side(doc: dict, key: str) -> int:
    value = doc[key]
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SIDE:
        raise ConfigError(key, f"must be a whole number of pixels from 1 to {MAX_SIDE:,}, got {shown(value)}")
    return value


def _intrinsics(doc: dict) -> Intrinsics:
    if "width" not in doc or "height" not in doc:
        raise ConfigError("width/height", "the image size in pixels is missing")
    width, height = _side(doc, "width"), _side(doc, "height")
    if "fx" in doc:
        fx = _number(doc, "fx")
        return Intrinsics(width, height, fx, _number(doc, "fy", fx), _number(doc, "cx", width / 2),
                          _number(doc, "cy", height / 2))
    if "hfov_deg" in doc:
        return Intrinsics.from_hfov(width, height, _number(doc, "hfov_deg"))
    if "focal_mm" in doc and "sensor_width_mm" in doc:
        return Intrinsics.from_focal(width, height, _number(doc, "focal_mm"), _number(doc, "sensor_width_mm"))
    raise ConfigError("hfov_deg", "give fx (pixels), hfov_deg, or focal_mm with sensor_width_mm")


def _origin(doc: dict) -> tuple[float | None, float | None]:
    origin = doc.get("origin")
    if origin is None:
        return None, None
    if not isinstance(origin, dict) or not {"lat", "lon"} <= origin.keys():
        raise ConfigError("origin", 'expected {"lat": ..., "lon": ...}')
    lat, lon = _number(origin, "lat"), _number(origin, "lon")
    if not (abs(lat) <= 90 and abs(lon) <= 180):
        raise ConfigError("origin", f"lat {lat}, lon {lon} out of range")
    return lat, lon
