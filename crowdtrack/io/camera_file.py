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
_ORIGIN_KEYS = frozenset({"lat", "lon", "ground_height_m"})
#: The one camera model the map knows: a rectilinear pinhole. A fisheye read as one would put every
#: point off the image's centre in the wrong place, so any other model is refused, not approximated.
MODELS = ("pinhole",)
#: The pixel convention the geometry uses (``crowdtrack.geo.camera``), as ``crowdtrack sim`` writes it.
PIXEL_CONVENTIONS = ("pixel i covers [i, i+1)",)
#: How far two focal lengths given two ways (``fx``, ``hfov_deg``, the lens) may disagree: the rounding
#: of a spec sheet's field of view is well under this; more is two different cameras in one file.
FOCAL_TOLERANCE = 0.01
#: The range of the origin's ground height above sea level, m: the Dead Sea shore (-430 m) to above
#: the highest ground anyone flies from (Everest is 8849 m); outside it the value is in other units.
GROUND_HEIGHT_RANGE_M = (-500.0, 9000.0)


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
        InputError: a missing or unreadable file, unknown keys (in ``origin`` too), a ``model`` other
            than pinhole or another ``pixel_convention``, no image size, neither a focal length in
            pixels, a field of view nor a lens, two of them that disagree, ``fy``/``cx``/``cy`` without
            ``fx``, a principal point outside the image, or values out of range.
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
        _check_labels(doc)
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


def _check_labels(doc: dict) -> None:
    """Refuse a ``model`` or ``pixel_convention`` other than the geometry's: the numbers would be read in
    a sense the file does not mean."""
    for key, allowed in (("model", MODELS), ("pixel_convention", PIXEL_CONVENTIONS)):
        if key in doc and doc[key] not in allowed:
            raise ConfigError(key, f"must be {' or '.join(map(repr, allowed))}, got {shown(doc[key])}")


def _intrinsics(doc: dict) -> Intrinsics:
    if "width" not in doc or "height" not in doc:
        raise ConfigError("width/height", "the image size in pixels is missing")
    width, height = _side(doc, "width"), _side(doc, "height")
    focals = _focal_lengths(doc, width, height)
    if not focals:
        raise ConfigError("hfov_deg", "give fx (pixels), hfov_deg, or focal_mm with sensor_width_mm")
    _check_agree(focals)
    if "fx" not in doc:
        for key in ("fy", "cx", "cy"):
            if key in doc:
                raise ConfigError(key, "is read only with fx (give fx, fy, cx and cy in pixels together)")
        return next(iter(focals.values()))
    intr = focals["fx"]
    cx, cy = _number(doc, "cx", width / 2), _number(doc, "cy", height / 2)
    for key, value, side in (("cx", cx, width), ("cy", cy, height)):
        if not 0.0 <= value <= side:
            raise ConfigError(key, f"the principal point must lie in the image, [0, {side}] px, got {value:g}")
    return Intrinsics(width, height, intr.fx, _number(doc, "fy", intr.fx), cx, cy)


def _focal_lengths(doc: dict, width: int, height: int) -> dict[str, Intrinsics]:
    """The intrinsics of each way the file gives the focal length (``fx``, ``hfov_deg``, the lens)."""
    out: dict[str, Intrinsics] = {}
    if "fx" in doc:
        fx = _number(doc, "fx")
        out["fx"] = Intrinsics(width, height, fx, fx, width / 2, height / 2)
    if "hfov_deg" in doc:
        out["hfov_deg"] = Intrinsics.from_hfov(width, height, _number(doc, "hfov_deg"))
    if ("focal_mm" in doc) != ("sensor_width_mm" in doc):
        given, missing = ("focal_mm", "sensor_width_mm") if "focal_mm" in doc else ("sensor_width_mm", "focal_mm")
        raise ConfigError(given, f"is read only with {missing} (the lens needs both)")
    if "focal_mm" in doc:
        out["focal_mm"] = Intrinsics.from_focal(width, height, _number(doc, "focal_mm"),
                                                _number(doc, "sensor_width_mm"))
    return out


def _check_agree(focals: dict[str, Intrinsics]) -> None:
    """Refuse focal lengths given more than one way that differ by more than :data:`FOCAL_TOLERANCE`
    (``crowdtrack sim`` writes ``fx`` and ``hfov_deg`` together, which agree)."""
    (first, ref), *others = focals.items()
    for key, intr in others:
        if abs(intr.fx - ref.fx) > FOCAL_TOLERANCE * ref.fx:
            raise ConfigError(key, f"gives a focal length of {intr.fx:.1f} px but {first} gives {ref.fx:.1f} px "
                                   f"(hfov {intr.hfov_deg:.1f} against {ref.hfov_deg:.1f} degrees): give one of them")


def _origin(doc: dict) -> tuple[float | None, float | None]:
    origin = doc.get("origin")
    if origin is None:
        return None, None
    if not isinstance(origin, dict) or not {"lat", "lon"} <= origin.keys():
        raise ConfigError("origin", 'expected {"lat": ..., "lon": ...}')
    unknown = sorted(set(origin) - _ORIGIN_KEYS)
    if unknown:
        raise ConfigError("origin", f"unknown keys {unknown}; known: {sorted(_ORIGIN_KEYS)}")
    lat, lon = _number(origin, "lat"), _number(origin, "lon")
    if not (abs(lat) <= 90 and abs(lon) <= 180):
        raise ConfigError("origin", f"lat {lat}, lon {lon} out of range")
    if "ground_height_m" in origin:
        ground = _number(origin, "ground_height_m")
        low, high = GROUND_HEIGHT_RANGE_M
        if not low <= ground <= high:
            raise ConfigError("origin.ground_height_m", f"must be in [{low:g}, {high:g}] m above sea level, "
                                                        f"got {ground:g}")
    return lat, lon
