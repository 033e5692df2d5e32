"""The live alert rules (hysteresis, minimum duration), their syntax in the lines/zones file, and the
live line counts against the whole-flight ones of ``crowdtrack geo``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.geo.alerts import AlertRule, AlertWatch, parse_alert
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.georef import FramePoses, GroundTracks
from crowdtrack.geo.lines import CountingLine, LineConfig, count_lines
from crowdtrack.geo.live_counts import LiveLine, LiveZone
from crowdtrack.io.zones import read_lines_and_zones


def _run(watch: AlertWatch, values: list[float], fps: float = 1.0) -> list[tuple[str, float]]:
    out = []
    for k, v in enumerate(values):
        event = watch.update(v, k / fps)
        if event is not None:
            out.append((event.state, event.time_s))
    return out


def test_an_alert_raises_only_after_its_duration_and_a_dip_restarts_the_clock() -> None:
    watch = AlertWatch(AlertRule("zone", "stage", "density_per_m2", 4.0, for_s=3.0))
    #              t: 0    1    2    3    4    5    6    7    8
    events = _run(watch, [4.5, 4.6, 3.9, 4.1, 4.2, 4.3, 4.4, 4.0, 4.0])
    assert events == [("raised", 6.0)]  # the dip at t=2 restarted the clock at t=3; 3 s later: t=6
    assert watch.active


def test_hysteresis_clears_only_below_the_clear_ratio_and_raises_again_once() -> None:
    watch = AlertWatch(AlertRule("zone", "stage", "occupancy", 10.0, for_s=0.0))
    events = _run(watch, [10, 9, 8.5, 10.5, 8.1, 7.9, 8.5, 9.9, 10, 12, 7.0])
    # raised at 0; 9, 8.5, 8.1 stay above 0.8 x 10 = 8: still raised; 7.9 clears; 10 raises again; 7 clears
    assert events == [("raised", 0.0), ("cleared", 5.0), ("raised", 8.0), ("cleared", 10.0)]


def test_no_value_neither_raises_nor_clears() -> None:
    watch = AlertWatch(AlertRule("line", "gate", "flow_per_min", 60.0, for_s=2.0))
    assert _run(watch, [70, math.nan, 70, 70, 70]) == [("raised", 4.0)]  # NaN restarted the clock
    assert _run(watch, [math.nan, math.nan]) == [] and watch.active


def test_rules_refuse_what_makes_no_sense() -> None:
    with pytest.raises(ConfigError, match="flow_per_min"):
        AlertRule("zone", "z", "flow_per_min", 1.0)
    with pytest.raises(ConfigError, match="> 0"):
        AlertRule("zone", "z", "density_per_m2", 0.0)
    with pytest.raises(ConfigError, match="unknown key"):
        parse_alert("zone", "z", {"density": 4.0})
    with pytest.raises(ConfigError, match="names no threshold"):
        parse_alert("line", "l", {"for_s": 10})
    with pytest.raises(ConfigError, match="must be a number"):
        parse_alert("line", "l", {"flow_per_min": "60"})
    both = parse_alert("zone", "z", {"density_per_m2": 4, "occupancy": 200, "for_s": 10})
    assert [(r.metric, r.threshold, r.for_s) for r in both] == [("density_per_m2", 4.0, 10.0),
                                                                  ("occupancy", 200.0, 10.0)]


def test_the_lines_file_carries_alerts_in_yaml_and_geojson(tmp_path: Path) -> None:
    yaml = tmp_path / "z.yaml"
    yaml.write_text("lines:\n  - name: gate\n    points: [[52.4065, 16.9251], [52.4065, 16.9254]]\n"
                    "    alert: {flow_per_min: 60, for_s: 10}\n"
                    "zones:\n  - name: stage\n"
                    "    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254]]\n"
                    "    alert: {density_per_m2: 4.0, for_s: 10}\n"
                    "  - name: quiet\n    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4067, 16.9254]]\n")
    shapes = read_lines_and_zones(yaml)
    assert [(r.kind, r.name, r.metric, r.threshold, r.for_s) for r in shapes.alerts] == [
        ("line", "gate", "flow_per_min", 60.0, 10.0), ("zone", "stage", "density_per_m2", 4.0, 10.0)]
    geojson = tmp_path / "z.geojson"
    geojson.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "stage", "alert": {"occupancy": 30}},
         "geometry": {"type": "Polygon", "coordinates": [[[16.925, 52.4066], [16.9254, 52.4066], [16.9254, 52.4068],
                                                          [16.925, 52.4066]]]}}]}))
    assert [(r.name, r.metric, r.for_s) for r in read_lines_and_zones(geojson).alerts] == [("stage", "occupancy", 0.0)]
    bad = tmp_path / "bad.yaml"
    bad.write_text("zones:\n  - name: stage\n    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254]]\n"
                   "    alert: {flow_per_min: 60}\n")
    with pytest.raises(InputError, match="zone 'stage': alert: unknown key"):
        read_lines_and_zones(bad)


def _tracks(rng: np.random.Generator, people: int, frames: int) -> GroundTracks:
    """People wandering across the origin (a random walk with drift), every frame."""
    start = rng.uniform(-6, 6, (people, 2))
    steps = rng.normal(0, 0.4, (frames, people, 2)) + np.array([0.15, 0.0])
    path = start + np.cumsum(steps, axis=0)  # (F, P, 2)
    frame = np.repeat(np.arange(1, frames + 1), people)
    ids = np.tile(np.arange(1, people + 1), frames)
    en = path.reshape(-1, 2)
    zeros = np.zeros(len(frame))
    return GroundTracks(frame, ids, en[:, 0], en[:, 1], zeros, zeros, zeros + 1, 5.0, frames, 52.0, 17.0)


def test_live_line_counts_equal_the_whole_flight_counts() -> None:
    rng = np.random.default_rng(3)
    tracks = _tracks(rng, 30, 120)
    f = tracks.num_frames
    poses = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.zeros(f), np.zeros(f),
                                   np.full(f, 60.0), np.zeros(f), np.full(f, -90.0), np.zeros(f), fps=5.0)
    line = CountingLine("gate", (51.99996, 17.0), (52.00004, 17.0))  # 9 m north-south through the origin
    whole, = count_lines(tracks, poses, [line], LineConfig(min_frames=3))
    live = LiveLine("gate", *line.enu(52.0, 17.0), LineConfig(min_frames=3))
    for k in range(1, f + 1):
        at = tracks.frame == k
        live.update(k, (k - 1) / 5.0, tracks.track_id[at], np.column_stack([tracks.east_m[at], tracks.north_m[at]]))
    assert whole.in_total + whole.out_total > 10  # the test crosses the line often
    assert (live.in_total, live.out_total) == (whole.in_total, whole.out_total)


def test_flicker_across_a_line_counts_nothing_and_flow_is_per_minute() -> None:
    live = LiveLine("gate", np.array([0.0, -5.0]), np.array([0.0, 5.0]), LineConfig(min_frames=3))
    xs = [-1, -1, -1, 0.2, -0.2, 0.2, -0.2, 1, 1, 1]  # flicker, then across for good
    for k, x in enumerate(xs, 1):
        live.update(k, k * 1.0, np.array([7]), np.array([[x, 0.0]]))
    assert (live.in_total, live.out_total) == (0, 1)  # east across a north-going line: its right, "out"
    assert live.flow_per_min(10.0) == pytest.approx(6.0)  # 1 crossing in the first 10 s


def test_zone_occupancy_and_area() -> None:
    zone = LiveZone("box", np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 5.0], [0.0, 5.0]]))
    assert zone.area_m2 == 20.0
    assert zone.occupancy(np.array([[1.0, 1.0], [3.0, 4.0], [5.0, 1.0], [np.nan, np.nan]])) == 2
