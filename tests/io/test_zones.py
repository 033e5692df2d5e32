"""Lines and zones files: the documented YAML and GeoJSON forms, and one clear error per mistake."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdtrack.errors import InputError
from crowdtrack.io.zones import read_lines_and_zones

EXAMPLE = """\
lines:
  - name: gate A
    points: [[52.40650, 16.92510], [52.40650, 16.92540]]   # [lat, lon] pairs, as users copy them from maps
zones:
  - name: stage
    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254], [52.4068, 16.9250]]
"""


def write(tmp_path: Path, text: str, name: str = "areas.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_yaml_example(tmp_path: Path) -> None:
    got = read_lines_and_zones(write(tmp_path, EXAMPLE))
    (gate,), (stage,) = got.lines, got.zones
    assert (gate.name, gate.a, gate.b) == ("gate A", (52.4065, 16.9251), (52.4065, 16.9254))
    assert stage.name == "stage" and stage.points[2] == (52.4068, 16.9254) and len(stage.points) == 4


def test_yaml_with_only_zones(tmp_path: Path) -> None:
    got = read_lines_and_zones(write(tmp_path, "zones:" + EXAMPLE.split("zones:")[1], "areas.yml"))
    assert got.lines == () and [z.name for z in got.zones] == ["stage"]


def feature(kind: str, coords: object, name: str | None = None) -> dict:
    props = {} if name is None else {"name": name}
    return {"type": "Feature", "properties": props, "geometry": {"type": kind, "coordinates": coords}}


def test_geojson_lines_and_polygons(tmp_path: Path) -> None:
    ring = [[16.9250, 52.4066], [16.9254, 52.4066], [16.9254, 52.4068], [16.9250, 52.4068], [16.9250, 52.4066]]
    doc = {"type": "FeatureCollection", "features": [
        feature("LineString", [[16.92510, 52.40650], [16.92540, 52.40650, 80.0]], "gate A"),
        feature("Polygon", [ring], "stage"),
        feature("LineString", [[16.9, 52.4], [16.91, 52.4]]),
    ]}
    got = read_lines_and_zones(write(tmp_path, json.dumps(doc), "areas.geojson"))
    assert [line.name for line in got.lines] == ["gate A", "line 2"]
    assert got.lines[0].a == (52.4065, 16.9251) and got.lines[0].b == (52.4065, 16.9254)  # [lon, lat] -> (lat, lon)
    assert got.zones[0].name == "stage" and len(got.zones[0].points) == 4  # the closing position dropped
    assert got.zones[0].points[1] == (52.4066, 16.9254)


def test_single_geojson_feature(tmp_path: Path) -> None:
    got = read_lines_and_zones(write(tmp_path, json.dumps(feature("LineString", [[17.0, 52.0], [17.001, 52.0]])),
                                     "one.json"))
    assert len(got.lines) == 1 and got.zones == ()


YAML_ERRORS = [
    pytest.param("lines: []\nzones: []\nextra: 1\n", "unknown key.*'extra'", id="unknown-top-key"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17], [52, 17.1]]\n    colour: red\n", "unknown key.*'colour'",
                 id="unknown-entry-key"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17], [52, 17.1], [52, 17.2]]\n", "exactly 2 points",
                 id="line-with-3-points"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17]]\n", "exactly 2 points", id="line-with-1-point"),
    pytest.param("zones:\n  - name: z\n    points: [[52, 17], [52, 17.1]]\n", "at least 3 points",
                 id="zone-with-2-points"),
    pytest.param("lines:\n  - name: a\n    points: [[116.39, 39.91], [116.40, 39.91]]\n",
                 "latitude 116.39 outside.*looks like \\[lon, lat\\]", id="lon-lat-swap"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 190], [52, 17]]\n", "longitude 190.0 outside",
                 id="longitude-out-of-range"),
    pytest.param("zones:\n  - name: z\n    points: [[-95, 100], [52, 17], [52, 18]]\n", "latitude -95.0 outside",
                 id="latitude-out-of-range"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17], [52, 17]]\n", "both ends", id="zero-length-line"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17], [52, north]]\n", "not a pair of numbers",
                 id="not-a-number"),
    pytest.param("lines:\n  - points: [[52, 17], [52, 17.1]]\n", "needs both name and points", id="no-name"),
    pytest.param("lines:\n  - name: a\n    points: [[52, 17], [52, 17.1]]\n  - name: a\n    points: [[52, 17], "
                 "[52, 17.2]]\n", "'a' is used more than once", id="repeated-name"),
    pytest.param("", "expected a mapping", id="empty-file"),
    pytest.param("lines:\n", "no lines and no zones", id="nothing-defined"),
    pytest.param("lines: {name: a}\n", "must be a list", id="lines-not-a-list"),
    pytest.param("lines:\n  - [52, 17]\n", "expected a mapping with name and points", id="entry-not-a-mapping"),
]


@pytest.mark.parametrize(("text", "message"), YAML_ERRORS)
def test_yaml_errors_name_the_file_and_the_problem(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=message) as err:
        read_lines_and_zones(path)
    assert err.value.path == str(path)


@pytest.mark.parametrize("points", ["[[52, 17], [52.001, 17.001], [52, 17.001], [52.001, 17]]",  # a bow tie
                                    "[[52, 17], [52.001, 17.001], [52.002, 17.002]]"])  # on one line
def test_a_zone_is_named_once_in_its_error(tmp_path: Path, points: str) -> None:
    path = write(tmp_path, f"zones:\n  - name: stage\n    points: {points}\n")
    with pytest.raises(InputError) as err:
        read_lines_and_zones(path)
    assert str(err.value).count("zone 'stage'") == 1, str(err.value)


def test_invalid_yaml_names_its_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not valid YAML") as err:
        read_lines_and_zones(write(tmp_path, "lines:\n  - name: a\n    points: [[52, 17]\n"))
    assert err.value.line is not None


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such lines/zones file"):
        read_lines_and_zones(tmp_path / "nope.yaml")


GEOJSON_ERRORS = [
    pytest.param(feature("LineString", [[52.4, 16.9], [52.41, 95.0]]), "out of range.*\\[lon, lat\\]",
                 id="latitude-out-of-range"),
    pytest.param(feature("Point", [16.9, 52.4]), "'Point' is neither", id="point"),
    pytest.param(feature("LineString", [[16.9, 52.4], [16.91, 52.4], [16.92, 52.4]]), "exactly 2 points",
                 id="polyline"),
    pytest.param(feature("Polygon", [[[16.9, 52.4], [16.91, 52.4], [16.9, 52.4]]]), "at least 3 points",
                 id="degenerate-polygon"),
    pytest.param({"type": "Topology"}, "FeatureCollection", id="not-geojson"),
]


@pytest.mark.parametrize(("doc", "message"), GEOJSON_ERRORS)
def test_geojson_errors(tmp_path: Path, doc: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        read_lines_and_zones(write(tmp_path, json.dumps(doc), "areas.geojson"))


def test_invalid_json_names_its_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not valid JSON") as err:
        read_lines_and_zones(write(tmp_path, '{"type": "FeatureCollection",\n "features": [,]}', "a.geojson"))
    assert err.value.line == 2


def test_a_file_that_is_not_utf8_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "lines.yaml"
    bad.write_bytes(b"lines:\n  - name: \xff\xfe gate\n")
    with pytest.raises(InputError, match="not UTF-8"):
        read_lines_and_zones(bad)
