"""Counting lines and zones: exact walks across, along, around and back, and a per-track reference."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.georef import FramePoses, GroundTracks
from crowdtrack.geo.lines import (
    CountingLine,
    LineConfig,
    LineCount,
    Zone,
    count_lines,
    points_in_polygon,
    zone_samples,
    zone_stats,
)

K = Intrinsics.from_hfov(1920, 1080, 69.0)
LAT0, LON0 = 52.4064, 16.9252
FPS = 5.0


def hover(f: int, east: np.ndarray | float = 0.0) -> FramePoses:
    return FramePoses.from_arrays(K, LAT0, LON0, np.broadcast_to(np.asarray(east, float), (f,)).copy(), np.zeros(f),
                      np.full(f, 60.0), np.zeros(f), np.full(f, -90.0), np.zeros(f), FPS)


def latlon(en: tuple[float, float]) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(en[0], en[1], 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def line(a: tuple[float, float], b: tuple[float, float], name: str = "gate") -> CountingLine:
    """A line drawn between two ENU points (m)."""
    return CountingLine(name, latlon(a), latlon(b))


#: from (0, -5) to (0, 5), northwards: its left, the west, is "in"
GATE = line((0.0, -5.0), (0.0, 5.0))


def walks(*paths: tuple[int, np.ndarray, np.ndarray] | tuple[int, np.ndarray, np.ndarray, np.ndarray],
          num_frames: int | None = None) -> GroundTracks:
    """Tracks from (id, east, north[, frames]) paths; frames default to 1, 2, 3, ..."""
    rows = []
    for p in paths:
        tid, east, north = p[0], np.asarray(p[1], float), np.asarray(p[2], float)
        frame = np.asarray(p[3]) if len(p) == 4 else np.arange(1, len(east) + 1)
        rows.append((frame, np.full(len(east), tid), east, north))
    frame, tid, east, north = (np.concatenate(c) for c in zip(*rows, strict=True))
    order = np.lexsort((tid, frame))
    lat, lon, _ = pymap3d.enu2geodetic(east[order], north[order], 0.0 * east, LAT0, LON0, 0.0)
    return GroundTracks(frame[order].astype(np.int64), tid[order].astype(np.int64), east[order], north[order],
                        lat, lon, np.ones(len(east)), FPS, num_frames or int(frame.max()), LAT0, LON0)


def count(t: GroundTracks, lines: tuple[CountingLine, ...] = (GATE,), config: LineConfig | None = None,
          poses: FramePoses | None = None) -> tuple[LineCount, ...]:
    return count_lines(t, hover(t.num_frames) if poses is None else poses, lines, config or LineConfig())


def test_walk_straight_through_counts_one_in() -> None:
    c, = count(walks((1, np.linspace(8, -8, 17), np.zeros(17))))  # east to west: into the left side
    assert (c.in_total, c.out_total, c.net) == (1, 0, 1)
    assert c.event_track.tolist() == [1] and c.event_frame.tolist() == [9] and c.event_in.tolist() == [True]
    np.testing.assert_allclose(c.in_direction, [-1.0, 0.0], atol=1e-6)  # the report's arrow points west


def test_walk_across_the_extension_past_the_end_counts_nothing() -> None:
    c, = count(walks((1, np.linspace(8, -8, 17), np.full(17, 7.0))))  # crosses x = 0 at north 7 > 5
    assert (c.in_total, c.out_total) == (0, 0)


def test_walk_along_the_line_counts_nothing() -> None:
    c, = count(walks((1, np.full(20, 0.5), np.linspace(-10, 10, 20))))
    assert (c.in_total, c.out_total) == (0, 0)


@pytest.mark.parametrize(("east", "expected"), [
    pytest.param([3, 3, 3, -1, -1, 3, 3, 3], (0, 0), id="two-points-over-and-back"),
    pytest.param([3, 3, 3, -1, 3, -1, 3, 3, 3], (0, 0), id="flicker"),
    pytest.param([3, 3, 3, -1, -1, -1, 3, 3, 3], (1, 1), id="three-points-over-is-a-visit"),
    pytest.param([3, -1, -1, -1, -1], (0, 0), id="starting-side-never-held"),
    pytest.param([3, 3, 3, -1, -1], (0, 0), id="ends-too-soon-on-the-new-side"),
    pytest.param([3, 3, 3, -1, 3, -1, -1, -1], (1, 0), id="flicker-then-over"),
])
def test_hysteresis(east: list[float], expected: tuple[int, int]) -> None:
    c, = count(walks((1, east, np.zeros(len(east)))))
    assert (c.in_total, c.out_total) == expected


def test_in_then_out_is_net_zero() -> None:
    east = np.r_[np.linspace(6, -6, 13), np.linspace(-6, 6, 13)]  # on the line (east 0) at frames 7 and 20
    c, = count(walks((1, east, np.zeros(26))))
    assert (c.in_total, c.out_total, c.net) == (1, 1, 0)
    # a point on the line is on its left ("in") side: in at frame 7, out at frame 21 (the first at east > 0)
    assert c.event_in.tolist() == [True, False] and c.event_frame.tolist() == [7, 21]


def test_crossing_with_a_gap_counts_up_to_max_gap() -> None:
    frames = np.r_[1:6, 21:26]  # not seen for 15 frames while crossing
    t = walks((1, np.r_[np.full(5, 4.0), np.full(5, -4.0)], np.zeros(10), frames))
    assert count(t)[0].in_total == 1
    assert count(t, config=LineConfig(max_gap=10))[0].in_total == 0


def test_gap_crossing_beyond_max_gap_still_changes_side() -> None:
    # west -> (long gap) east: uncounted; then back west through the segment: in 1, out 0
    frames = np.r_[1:4, 100:106]
    east = np.r_[np.full(3, -4.0), 4.0, 4.0, 4.0, -4.0, -4.0, -4.0]
    c, = count(walks((1, east, np.zeros(9), frames)))
    assert (c.in_total, c.out_total) == (1, 0)


def test_around_the_end_then_through() -> None:
    # west to east past the end (not counted), then back west through the segment: in 1
    east = np.r_[np.linspace(-6, 6, 7), np.linspace(6, -6, 7)]
    north = np.r_[np.full(7, 9.0), np.zeros(7)]
    c, = count(walks((1, east, north)))
    assert (c.in_total, c.out_total) == (1, 0)


def test_several_tracks_and_lines_and_time_bins() -> None:
    # 5 fps, 10 s bins: track 1 crosses in at frame 9 (t = 1.6 s), track 2 out at frame 70 (13.8 s)
    t = walks((1, np.linspace(8, -8, 17), np.zeros(17)),
              (2, np.linspace(-8, 8, 17), np.ones(17), np.arange(62, 79)),
              (3, np.zeros(17) + 20, np.linspace(-8, 8, 17)), num_frames=120)
    other = line((30.0, 0.0), (10.0, 0.0), "other")  # westwards: its left is the south
    gate, far = count(t, (GATE, other))
    assert gate.bin_in.tolist() == [1, 0, 0] and gate.bin_out.tolist() == [0, 1, 0] and gate.bin_s == 10.0
    assert (far.in_total, far.out_total) == (0, 1)  # track 3 walks north out of the south side
    assert far.event_track.tolist() == [3]


def test_unobserved_line_has_observed_fraction_zero() -> None:
    f = 60
    t = walks((1, np.linspace(8, -8, 17), np.zeros(17)), num_frames=f)
    far = line((500.0, -5.0), (500.0, 5.0), "far")
    gate, unseen = count(t, (GATE, far))
    assert gate.observed_fraction == 1.0 and unseen.observed_fraction == 0.0
    assert unseen.bin_observed.tolist() == [0.0, 0.0] and (unseen.in_total, unseen.out_total) == (0, 0)
    half, = count(t, (GATE,), poses=hover(f, np.r_[np.zeros(30), np.full(30, 500.0)]))
    # 12 s in 10 s bins: the first holds frames 1..50, seen in 1..30; the second frames 51..60, unseen
    assert half.observed_fraction == 0.5 and half.bin_observed.tolist() == [0.6, 0.0]


def test_partly_visible_line() -> None:
    # a line from east 30 m to 50 m: the image ends at 41.25 m, so 9 of the 16 samples (30 .. 41.25) are in
    c, = count(walks((1, [0.0], [0.0]), num_frames=4), (line((30.0, 0.0), (50.0, 0.0)),))
    assert c.observed_fraction == pytest.approx(np.mean(np.linspace(30, 50, 16) < 60 * math.tan(math.radians(34.5))))


def test_configuration_is_checked() -> None:
    with pytest.raises(ConfigError, match="min_frames"):
        LineConfig(min_frames=0)
    with pytest.raises(ConfigError, match="both ends"):
        CountingLine("x", (52.0, 17.0), (52.0, 17.0))
    with pytest.raises(ConfigError, match="latitude"):
        CountingLine("x", (95.0, 17.0), (52.0, 17.0))
    with pytest.raises(ConfigError, match="at least 3"):
        Zone("z", ((52.0, 17.0), (52.1, 17.0)))


def reference_events(t: GroundTracks, a: np.ndarray, b: np.ndarray, config: LineConfig) -> list[tuple[int, int, bool]]:
    """The rules one point at a time, per track: (track, frame, went_in) of every counted crossing."""
    events = []
    for tid in np.unique(t.track_id):
        sel = np.flatnonzero(t.track_id == tid)
        sel = sel[np.argsort(t.frame[sel])]
        held, run_side, run_start = None, None, 0
        for k, i in enumerate(sel):
            p = np.array([t.east_m[i], t.north_m[i]])
            side = bool((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0)
            if side != run_side:
                run_side, run_start = side, k
            if k - run_start + 1 != config.min_frames:
                continue
            if held is not None and held != side and _step_meets(t, sel[run_start - 1], sel[run_start], a, b, config):
                events.append((int(tid), int(t.frame[sel[run_start]]), side))
            held = side
    return sorted(events, key=lambda e: (e[1], e[0]))


def _step_meets(t: GroundTracks, i: int, j: int, a: np.ndarray, b: np.ndarray, config: LineConfig) -> bool:
    if t.frame[j] - t.frame[i] > config.max_gap:
        return False
    p0, p1 = np.array([t.east_m[i], t.north_m[i]]), np.array([t.east_m[j], t.north_m[j]])
    s, u = np.linalg.solve(np.column_stack([p1 - p0, a - b]), a - p0)  # p0 + s (p1 - p0) = a + u (b - a)
    return bool(0 <= u <= 1)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), min_frames=st.integers(1, 5), max_gap=st.integers(1, 4),
       half_length=st.sampled_from([3.0, 1000.0]))
def test_matches_the_per_track_rules(seed: int, min_frames: int, max_gap: int, half_length: float) -> None:
    rng = np.random.default_rng(seed)
    paths = []
    for tid in range(12):
        n = int(rng.integers(1, 40))
        frames = 1 + np.cumsum(rng.integers(1, 4, n)) - 1  # steps of 1..3 frames
        start = rng.uniform(-6, 6, 2)
        steps = rng.normal(0, 1.2, (n, 2))  # a wandering walk with flicker near the line
        pos = start + np.cumsum(steps, axis=0)
        paths.append((tid, pos[:, 0], pos[:, 1], frames))
    t = walks(*paths)
    a, b = np.array([0.3, -half_length]), np.array([-0.2, half_length])
    gate = line(tuple(a), tuple(b))
    config = LineConfig(min_frames=min_frames, max_gap=max_gap)
    c, = count(t, (gate,), config)
    a_m, b_m = c.a_m, c.b_m
    expected = reference_events(t, a_m, b_m, config)
    assert list(zip(c.event_track.tolist(), c.event_frame.tolist(), c.event_in.tolist(), strict=True)) == expected
    assert (c.in_total, c.out_total) == (sum(e[2] for e in expected), sum(not e[2] for e in expected))
    if half_length > 100 and max_gap >= 3:  # every crossing meets the segment and no step is too long
        net = 0
        for tid in np.unique(t.track_id):
            sides = _held_sides(t, tid, a_m, b_m, min_frames)
            net += int(sides[-1]) - int(sides[0]) if sides else 0
        assert c.net == net  # in - out: the net change of held side (in = 1) over all tracks


def _held_sides(t: GroundTracks, tid: int, a: np.ndarray, b: np.ndarray, min_frames: int) -> list[bool]:
    sel = np.flatnonzero(t.track_id == tid)
    d = b - a
    left = d[0] * (t.north_m[sel] - a[1]) - d[1] * (t.east_m[sel] - a[0]) >= 0
    held, run = [], 0
    for k in range(len(left)):
        run = run + 1 if k and left[k] == left[k - 1] else 1
        if run == min_frames:
            held.append(bool(left[k]))
    return held


# ---- zones ------------------------------------------------------------------------------------


def box(e0: float, n0: float, e1: float, n1: float, name: str = "stage") -> Zone:
    return Zone(name, tuple(latlon(p) for p in ((e0, n0), (e1, n0), (e1, n1), (e0, n1))))


def test_zone_occupancy_visitors_dwell() -> None:
    # zone [0, 10] x [0, 10]; 5 fps
    # track 1: inside in frames 1..4, then leaves (frames 5, 6 outside)      -> dwell 4 / 5 = 0.8 s
    # track 2: outside in frames 1, 2; inside 3, 4, 5; outside 6               -> dwell 3 / 5 = 0.6 s
    # track 3: never inside
    # occupancy: frame 1: 1, 2: 1, 3: 2, 4: 2, 5: 1, 6: 0
    t = walks((1, [5, 5, 5, 5, 15, 15], [5, 5, 5, 5, 5, 5]),
              (2, [-3, -1, 1, 3, 5, 12], [2, 2, 2, 2, 2, 2]),
              (3, [20, 20, 20, 20, 20, 20], [20, 20, 20, 20, 20, 20]))
    z, = zone_stats(t, hover(6), [box(0, 0, 10, 10)])
    assert z.occupancy.tolist() == [1, 1, 2, 2, 1, 0]
    assert z.unique_visitors == 2 and z.visitor_ids.tolist() == [1, 2]
    np.testing.assert_allclose(z.dwell_s, [0.8, 0.6])
    assert z.mean_dwell_s == pytest.approx(0.7)
    assert z.observed_fraction == 1.0
    assert z.area_m2 == pytest.approx(100.0, rel=1e-6)
    np.testing.assert_allclose(z.density, z.occupancy / z.area_m2)


def test_zone_without_visitors_and_unobserved() -> None:
    t = walks((1, [0.0, 0.0], [0.0, 0.0]))
    z, = zone_stats(t, hover(2), [box(400, 0, 410, 10, "far")])
    assert z.unique_visitors == 0 and math.isnan(z.mean_dwell_s) and z.observed_fraction == 0.0
    half, = zone_stats(t, hover(2, np.array([0.0, 300.0])), [box(0, 0, 10, 10)])
    assert half.observed_fraction == 0.5


def test_points_in_a_concave_polygon() -> None:
    # an L: [0, 4] x [0, 1] plus [0, 1] x [1, 4]
    ell = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]], float)
    pts = np.array([[0.5, 0.5], [3.5, 0.5], [0.5, 3.5], [2.0, 2.0], [3.5, 3.5], [-1, 0.5], [4.5, 0.5], [0.5, 4.5]])
    expected = [True, True, True, False, False, False, False, False]
    assert points_in_polygon(pts, ell).tolist() == expected
    assert points_in_polygon(pts, ell[::-1]).tolist() == expected  # clockwise too
    assert points_in_polygon(pts, np.vstack([ell, ell[:1]])).tolist() == expected  # a closed ring too
    assert points_in_polygon(np.zeros((0, 2)), ell).tolist() == []


def test_zone_samples_lie_inside() -> None:
    tri = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    s = zone_samples(tri)
    assert len(s) == 64 and points_in_polygon(s, tri).all()


def test_a_zone_whose_edges_cross_is_refused_naming_them() -> None:
    # a bow tie: its two lobes' signed areas cancel, which read as "no area" before
    with pytest.raises(ConfigError, match="edges 1 and 3 cross"):
        Zone("bow", ((52.4064, 16.9252), (52.4066, 16.9254), (52.4064, 16.9254), (52.4066, 16.9252)))
    # a lopsided bow tie has area, and was accepted
    with pytest.raises(ConfigError, match="cross"):
        Zone("bow", ((52.4064, 16.9252), (52.4070, 16.9254), (52.4064, 16.9254), (52.4066, 16.9252)))
    Zone("square", ((52.4064, 16.9252), (52.4064, 16.9254), (52.4066, 16.9254), (52.4066, 16.9252)))
    Zone("concave", ((0.0, 0.0), (0.0, 0.002), (0.001, 0.001), (0.002, 0.002), (0.002, 0.0)))


def test_a_zone_without_area_and_bins_shorter_than_a_frame_are_refused() -> None:
    with pytest.raises(ConfigError, match="no area"):
        Zone("flat", ((52.4064, 16.9252), (52.4065, 16.9253), (52.4066, 16.9254)))
    p = FramePoses.from_arrays(K, LAT0, LON0, *(np.zeros(2) for _ in range(2)), np.full(2, 60.0), np.zeros(2),
        np.full(2, -90.0),
                   np.zeros(2), fps=FPS)
    t = GroundTracks(np.array([1]), np.array([1]), *(np.zeros(1) for _ in range(4)), np.ones(1), FPS, 2, LAT0, LON0)
    with pytest.raises(ConfigError, match="at least one frame"):
        count_lines(t, p, [CountingLine("a", (52.4064, 16.9252), (52.4065, 16.9252))], LineConfig(bin_s=0.1))
