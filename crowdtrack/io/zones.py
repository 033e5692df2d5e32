"""Counting lines and zones from a YAML or GeoJSON file.

YAML takes ``[lat, lon]`` pairs, the order users copy from map sites::

    lines:
      - name: gate A
        points: [[52.40650, 16.92510], [52.40650, 16.92540]]   # A, B: the left of A->B is "in"
    zones:
      - name: stage
        points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254], [52.4068, 16.9250]]
        alert: {density_per_m2: 4.0, for_s: 10}   # optional: the live monitor's threshold

GeoJSON (RFC 7946, ``[lon, lat]``, as drawn in geojson.io or QGIS) gives a line per two-point
``LineString`` feature and a zone per ``Polygon`` feature (its outer ring), named by the ``name``
property (``line 1``, ``zone 1``, ... when a feature has none); an ``alert`` property holds the
same mapping as in YAML.

An entry's optional ``alert`` (:func:`crowdtrack.geo.alerts.parse_alert`): ``density_per_m2`` and/or
``occupancy`` for a zone, ``flow_per_min`` for a line, with ``for_s`` (how long the value must hold)
and ``clear_ratio``; ``crowdtrack track --serve`` raises them, the report ignores them.

Every problem is an :class:`~crowdtrack.errors.InputError` naming the file and the entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crowdtrack.config import parse_json, parse_yaml, read_text, shown
from crowdtrack.errors import ConfigError, InputError
from crowdtrack.geo.alerts import AlertRule, parse_alert
from crowdtrack.geo.lines import CountingLine, Zone

_TOP_KEYS = ("lines", "zones")
_ENTRY_KEYS = ("name", "points", "alert")


@dataclass(frozen=True, slots=True)
class LinesAndZones:
    """What a file defines.

    Attributes:
        lines: the counting lines, in file order.
        zones: the zones, in file order.
        alerts: the entries' alert thresholds, in file order (lines first).
    """

    lines: tuple[CountingLine, ...] = ()
    zones: tuple[Zone, ...] = ()
    alerts: tuple[AlertRule, ...] = ()


def read_lines_and_zones(path: str | Path) -> LinesAndZones:
    """Lines and zones from ``path``: GeoJSON for ``.geojson`` / ``.json``, YAML otherwise.

    Raises:
        InputError: a missing or unreadable file, unknown keys, a line without exactly 2 points, a
            zone with fewer than 3, coordinates out of range or in the wrong order, repeated names.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = Path(d) / "z.yaml"
    ...     _ = f.write_text("lines:\\n  - name: gate\\n    points: [[52.4065, 16.9251], [52.4065, 16.9254]]\\n")
    ...     read_lines_and_zones(f).lines[0].b
    (52.4065, 16.9254)
    """
    path = Path(path)
    text = read_text(path, "lines/zones file")
    if path.suffix.lower() in (".geojson", ".json"):
        return _from_geojson(path, text)
    return _from_yaml(path, text)


def _from_yaml(path: Path, text: str) -> LinesAndZones:
    doc = parse_yaml(text, path)
    if not isinstance(doc, dict):
        raise InputError(path, "expected a mapping with 'lines' and/or 'zones' lists")
    unknown = sorted(str(k) for k in doc if k not in _TOP_KEYS)
    if unknown:
        raise InputError(path, f"unknown key(s) {', '.join(map(repr, unknown))}; known: lines, zones")
    lines = tuple(_yaml_entry(path, "line", i, e) for i, e in enumerate(_list(path, doc, "lines"), 1))
    zones = tuple(_yaml_entry(path, "zone", i, e) for i, e in enumerate(_list(path, doc, "zones"), 1))
    alerts = [r for kind, entries in (("line", doc.get("lines")), ("zone", doc.get("zones")))
              for item, entry in zip(lines if kind == "line" else zones, entries or [], strict=True)
              for r in _alert(path, kind, item.name, entry.get("alert"))]
    return _finish(path, lines, zones, tuple(alerts))  # type: ignore[arg-type]


def _alert(path: Path, kind: str, name: str, entry: object) -> tuple[AlertRule, ...]:
    """An entry's alert thresholds (none without an ``alert``), a bad one refused naming the entry."""
    if entry is None:
        return ()
    try:
        return parse_alert(kind, name, entry)
    except ConfigError as err:
        raise InputError(path, f"{kind} {name!r}: {err.field}: {err.problem}") from None


def _list(path: Path, doc: dict[str, Any], key: str) -> list[Any]:
    value = doc.get(key)
    if value is None:
        return []
    if not isinstance(value, list):
        raise InputError(path, f"'{key}' must be a list of entries with name and points")
    return value


def _yaml_entry(path: Path, kind: str, number: int, entry: object) -> CountingLine | Zone:
    where = f"{kind} {number}"
    if not isinstance(entry, dict):
        raise InputError(path, f"{where}: expected a mapping with name and points")
    unknown = sorted(str(k) for k in entry if k not in _ENTRY_KEYS)
    if unknown:
        raise InputError(path, f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; known: name, points, "
                               "alert")
    if "name" not in entry or "points" not in entry:
        raise InputError(path, f"{where}: needs both name and points")
    if isinstance(entry["name"], bool) or not isinstance(entry["name"], str | int) or str(entry["name"]) == "":
        raise InputError(path, f"{where}: name must be a non-empty text, got {shown(entry['name'])}")
    name = str(entry["name"])
    pairs = _pairs(path, f"{kind} {name!r}", entry["points"])
    for lat, lon in pairs:
        if abs(lat) > 90.0 and abs(lon) <= 90.0:
            raise InputError(path, f"{kind} {name!r}: latitude {lat} outside [-90, 90]; the pair looks like "
                                   "[lon, lat], but this file takes [lat, lon] pairs as copied from maps")
    return _build(path, kind, name, pairs)


def _pairs(path: Path, where: str, points: object, lon_first: bool = False) -> list[tuple[float, float]]:
    """(lat, lon) tuples from a list of two (GeoJSON: two or three) numbers each."""
    if not isinstance(points, list):
        raise InputError(path, f"{where}: points must be a list of coordinate pairs, got {shown(points)}")
    out = []
    for p in points:
        sizes = (2, 3) if lon_first else (2,)
        ok = isinstance(p, list | tuple) and len(p) in sizes and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in p)
        if not ok:
            raise InputError(path, f"{where}: {shown(p)} is not a pair of numbers")
        out.append((float(p[1]), float(p[0])) if lon_first else (float(p[0]), float(p[1])))
    return out


def _build(path: Path, kind: str, name: str, pairs: list[tuple[float, float]]) -> CountingLine | Zone:
    if kind == "line" and len(pairs) != 2:
        raise InputError(path, f"line {name!r}: a counting line needs exactly 2 points (A, B), got {len(pairs)}")
    try:
        if kind == "line":
            return CountingLine(name, pairs[0], pairs[1])
        return Zone(name, tuple(pairs))
    except ConfigError as err:
        named = err.problem.startswith(f"{kind} {name!r}")  # the shape's own message names it already
        raise InputError(path, err.problem if named else f"{kind} {name!r}: {err.problem}") from None


def _finish(path: Path, lines: tuple[CountingLine, ...], zones: tuple[Zone, ...],
            alerts: tuple[AlertRule, ...] = ()) -> LinesAndZones:
    if not lines and not zones:
        raise InputError(path, "defines no lines and no zones")
    for kind, items in (("line", lines), ("zone", zones)):
        names = [item.name for item in items]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise InputError(path, f"{kind} name {repeated[0]!r} is used more than once")
    return LinesAndZones(lines, zones, alerts)


def _from_geojson(path: Path, text: str) -> LinesAndZones:
    doc = parse_json(text, path)
    if isinstance(doc, dict) and doc.get("type") == "Feature":
        doc = {"type": "FeatureCollection", "features": [doc]}
    if not (isinstance(doc, dict) and doc.get("type") == "FeatureCollection" and isinstance(doc.get("features"), list)):
        raise InputError(path, "expected a GeoJSON FeatureCollection (or one Feature)")
    lines: list[CountingLine] = []
    zones: list[Zone] = []
    alerts: list[AlertRule] = []
    for number, feature in enumerate(doc["features"], 1):
        geometry = feature.get("geometry") if isinstance(feature, dict) else None
        kind = geometry.get("type") if isinstance(geometry, dict) else None
        if kind not in ("LineString", "Polygon"):
            raise InputError(path, f"feature {number}: geometry {kind!r} is neither a line (LineString) nor a "
                                   "zone (Polygon)")
        props = feature.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(path, f"feature {number}: properties must be a JSON object, got {shown(props)}")
        coords = geometry.get("coordinates")
        if kind == "LineString":
            name = str(props.get("name", f"line {len(lines) + 1}"))
            lines.append(_geojson_item(path, "line", name, coords))  # type: ignore[arg-type]
            alerts.extend(_alert(path, "line", name, props.get("alert")))
        else:
            name = str(props.get("name", f"zone {len(zones) + 1}"))
            if not (isinstance(coords, list) and coords):
                raise InputError(path, f"zone {name!r}: a Polygon needs at least its outer ring")
            zones.append(_geojson_item(path, "zone", name, coords[0]))  # type: ignore[arg-type]
            alerts.extend(_alert(path, "zone", name, props.get("alert")))
    return _finish(path, tuple(lines), tuple(zones), tuple(alerts))


def _geojson_item(path: Path, kind: str, name: str, coords: object) -> CountingLine | Zone:
    pairs = _pairs(path, f"{kind} {name!r}", coords, lon_first=True)
    if kind == "zone" and len(pairs) > 1 and pairs[0] == pairs[-1]:
        pairs = pairs[:-1]  # GeoJSON rings repeat their first position
    for lat, lon in pairs:
        if abs(lat) > 90.0 and abs(lon) <= 90.0:
            raise InputError(path, f"{kind} {name!r}: [{lon}, {lat}] out of range (latitude {lat}): it looks like "
                                   "[lat, lon], but GeoJSON positions are [lon, lat]")
        if abs(lat) > 90.0 or abs(lon) > 180.0:
            raise InputError(path, f"{kind} {name!r}: [{lon}, {lat}] out of range; GeoJSON positions are "
                                   "[lon, lat] with lon in [-180, 180] and lat in [-90, 90]")
    return _build(path, kind, name, pairs)
