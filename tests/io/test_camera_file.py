"""The camera file: crowdtrack sim's layout, a field of view or a lens, and one clear error per mistake."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdtrack.errors import InputError
from crowdtrack.geo.camera import HEAD_HEIGHT_M, Intrinsics
from crowdtrack.io.camera_file import read_camera


def write(tmp_path: Path, doc: object) -> Path:
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(doc))
    return path


def test_the_three_layouts(tmp_path: Path) -> None:
    sim = read_camera(write(tmp_path, {"model": "pinhole", "width": 1920, "height": 1080, "fx": 1396.8, "fy": 1396.8,
                                       "cx": 960.0, "cy": 540.0, "hfov_deg": 69.0, "origin": {"lat": 52.4, "lon": 16.9},
                                       "head_height_m": 1.7, "pixel_convention": "pixel i covers [i, i+1)"}))
    assert (sim.intr.fx, sim.origin_lat, sim.origin_lon, sim.head_height_m) == (1396.8, 52.4, 16.9, 1.7)
    fov = read_camera(write(tmp_path, {"width": 3840, "height": 2160, "hfov_deg": 69.0}))
    assert fov.intr == Intrinsics.from_hfov(3840, 2160, 69.0) and fov.origin_lat is None
    assert fov.head_height_m == HEAD_HEIGHT_M
    lens = read_camera(write(tmp_path, {"width": 3840, "height": 2160, "focal_mm": 4.49, "sensor_width_mm": 6.17}))
    assert lens.intr.fx == pytest.approx(4.49 * 3840 / 6.17)


@pytest.mark.parametrize(("doc", "problem"), [
    ({"width": 100, "height": 50}, "give fx"),
    ({"height": 50, "hfov_deg": 60}, "image size"),
    ({"width": 100, "height": 50, "hfov_deg": 60, "zoom": 2}, "unknown keys"),
    ({"width": 100, "height": 50, "hfov_deg": 200}, "hfov_deg"),
    ({"width": 100, "height": 50, "hfov_deg": 60, "head_height_m": -1}, "head_height_m"),
    ({"width": 100, "height": 50, "hfov_deg": 60, "origin": {"lat": 95, "lon": 0}}, "out of range"),
    ({"width": 100, "height": 50, "hfov_deg": 60, "origin": [52, 16]}, "origin"),
    ({"width": "wide", "height": 50, "hfov_deg": 60}, "wide"),
    ([1, 2], "JSON object"),
])
def test_mistakes_name_the_file(tmp_path: Path, doc: object, problem: str) -> None:
    with pytest.raises(InputError, match=problem) as err:
        read_camera(write(tmp_path, doc))
    assert "camera.json" in str(err.value)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_camera(tmp_path / "none.json")
    (tmp_path / "camera.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_camera(tmp_path / "camera.json")
    (tmp_path / "camera.json").write_text('{"width": 100, "height": 50, "hfov_deg": NaN, "head_height_m": NaN}')
    with pytest.raises(InputError, match="NaN is not a JSON number"):
        read_camera(tmp_path / "camera.json")
    (tmp_path / "camera.json").write_text('{"width": 100, "height": 50, "hfov_deg": 60, "head_height_m": 1e400}')
    with pytest.raises(InputError, match="head_height_m"):
        read_camera(tmp_path / "camera.json")
