"""The live map refuses, before the first frame, what ``crowdtrack geo`` refuses of a file run: a camera
origin or lines far from the flight and positions no drone flies between. A stream gets no check of
the whole video before it starts, so ``live_geo`` makes those that need no video itself."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest

from crowdtrack.errors import InputError
from crowdtrack.io.zones import read_lines_and_zones
from crowdtrack.jobs._live_geo import live_geo
from crowdtrack.jobs.georeference import GeoOptions
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config, base = load_preset("tiny")
    return simulate_clip(replace(config, frames=5), 0, tmp_path_factory.mktemp("live-geo"), base)


def plan(clip: Path, *, camera: Path | None = None, telemetry: Path | None = None, lines: Path | None = None) -> object:
    shapes = read_lines_and_zones(lines) if lines is not None else None
    return live_geo(str(clip / "tiny.mp4"), telemetry or clip / "telemetry.csv", camera or clip / "camera.json",
                    GeoOptions(), shapes, 0, 25.0, (320, 180), lines)


def test_the_clips_own_files_give_a_live_map(clip: Path) -> None:
    assert len(plan(clip).poses.alt_m) >= 5  # type: ignore[attr-defined]  (as many frames as the log covers)


def test_a_camera_origin_on_another_continent_is_refused(clip: Path, tmp_path: Path) -> None:
    doc = json.loads((clip / "camera.json").read_text())
    doc["origin"] = {"lat": -33.0, "lon": 151.0, "ground_height_m": 0.0}
    far = tmp_path / "far.json"
    far.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="another flight's") as err:
        plan(clip, camera=far)
    assert err.value.path == str(far)


def test_lines_far_from_the_flight_are_refused(clip: Path, tmp_path: Path) -> None:
    lines = tmp_path / "lines.yaml"
    lines.write_text("lines:\n  - name: gate\n    points: [[-33.0, 151.0], [-33.0, 151.001]]\n")
    with pytest.raises(InputError, match="from the flight"):
        plan(clip, lines=lines)


def test_a_position_jump_in_the_telemetry_is_refused(clip: Path, tmp_path: Path) -> None:
    rows = list(csv.DictReader((clip / "telemetry.csv").open()))
    rows[2]["lat"] = "10.0"
    jump = tmp_path / "jump.csv"
    with jump.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with pytest.raises(InputError, match="jumps"):
        plan(clip, telemetry=jump)
