"""Counts, speeds and the density grid on small scenes with known answers, and their invariants."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.geo.analytics import SpeedConfig, Speeds, count_people, ground_speeds, speed_histogram, visible
from crowdtrack.geo.camera import Intrinsics, in_view, project
from crowdtrack.geo.density import DensityConfig, density_grid
from crowdtrack.geo.georef import FramePoses, GroundTracks

K = Intrinsics.from_hfov(1920, 1080, 69.0)
LAT0, LON0 = 52.4064, 16.9252
HALF_W = 60.0 * math.tan(math.radians(69.0 / 2))  # 41.25 m: half the nadir footprint at 60 m, east-west
HALF_H = HALF_W * 1080 / 1920  # 23.2 m north-south


def poses(east: np.ndarray, north: np.ndarray | None = None, heading: np.ndarray | float = 0.0,
          pitch: float = -90.0, fps: float = 25.0, alt: float = 60.0) -> FramePoses:
    f = len(east)
    north = np.zeros(f) if north is None else north
    return FramePoses.from_arrays(K, LAT0, LON0, np.asarray(east, float), np.asarray(north, float), np.full(f, alt),
                      np.broadcast_to(np.asarray(heading, float), (f,)).copy(), np.full(f, pitch), np.zeros(f), fps)


def hover(f: int, fps: float = 25.0) -> FramePoses:
    return poses(np.zeros(f), fps=fps)


def tracks(frame: np.ndarray, tid: np.ndarray, east: np.ndarray, north: np.ndarray, fps: float = 25.0,
           num_frames: int | None = None) -> GroundTracks:
    frame, tid = np.asarray(frame, np.int64), np.asarray(tid, np.int64)
    order = np.lexsort((tid, frame))
    east, north = np.asarray(east, float)[order], np.asarray(north, float)[order]
    lat, lon, _ = pymap3d.enu2geodetic(east, north, np.zeros(len(east)), LAT0, LON0, 0.0)
    return GroundTracks(frame[order], tid[order], east, north, np.atleast_1d(lat), np.atleast_1d(lon),
                        np.ones(len(east)), fps, int(frame.max()) if num_frames is None else num_frames, LAT0, LON0)


def test_counts_per_frame_and_unique() -> None:
    # frame 1: ids 1, 2; frame 2: none; frame 3: ids 2, 5, 7 -> 4 distinct ids, peak 3
    t = tracks([1, 1, 3, 3, 3], [1, 2, 2, 5, 7], np.zeros(5), np.zeros(5), num_frames=4)
    c = count_people(t)
    assert c.per_frame.tolist() == [2, 0, 3, 0]
    assert (c.unique, c.peak) == (4, 3)


def test_straight_walk_at_1_5_mps() -> None:
    n, fps, heading = 100, 25.0, math.radians(30.0)
    s = 1.5 * np.arange(n) / fps
    t = tracks(np.arange(1, n + 1), np.ones(n), 3.0 + s * math.sin(heading), -2.0 + s * math.cos(heading), fps)
    v = ground_speeds(t)
    np.testing.assert_allclose(v.speed_mps, 1.5, atol=1e-6)  # ends too: fewer points, still exact on a line
    np.testing.assert_allclose(v.east_mps, 1.5 * math.sin(heading), atol=1e-6)
    np.testing.assert_allclose(v.north_mps, 1.5 * math.cos(heading), atol=1e-6)


def test_speeds_per_track_whatever_else_is_in_the_frame() -> None:
    fps = 10.0
    a = (np.arange(1, 31), np.full(30, 4), np.arange(30) * 0.1, np.zeros(30))  # 1 m/s east
    b = (np.arange(5, 21), np.full(16, 9), np.zeros(16), -np.arange(16) * 0.2)  # 2 m/s south
    c = (np.array([7]), np.array([2]), np.array([5.0]), np.array([5.0]))  # one point: no speed
    both = tracks(*(np.concatenate(x) for x in zip(a, b, c, strict=True)), fps=fps)
    v = ground_speeds(both)
    speed = {tid: v.speed_mps[both.track_id == tid] for tid in (4, 9, 2)}
    np.testing.assert_allclose(speed[4], 1.0, atol=1e-9)
    np.testing.assert_allclose(speed[9], 2.0, atol=1e-9)
    assert np.isnan(speed[2]).all()


def test_speed_across_a_gap_uses_the_neighbours_in_time() -> None:
    # frames 1..3 then 40..42 at 1 m/s throughout (positions follow time): the window (about 1 s) holds
    # no neighbour of frame 3 after it, so the window ends at frame 3; the speed stays 1 m/s
    fps = 10.0
    frame = np.r_[1:4, 40:43]
    t = tracks(frame, np.ones(6), (frame - 1) / fps, np.zeros(6), fps)
    np.testing.assert_allclose(ground_speeds(t).speed_mps, 1.0, atol=1e-9)


def test_window_smooths_jitter() -> None:
    # standing still with +-0.1 m alternating jitter at 25 fps: one-frame differences give 5 m/s;
    # over the 1 s window (12 frames either side, an even count) the jitter cancels to 0
    n = 101
    t = tracks(np.arange(1, n + 1), np.ones(n), 0.1 * (-1.0) ** np.arange(n), np.zeros(n))
    v = ground_speeds(t, SpeedConfig(window_s=1.0)).speed_mps
    assert v[12:-12].max() < 1e-9
    with pytest.raises(ConfigError, match="window_s"):
        SpeedConfig(window_s=0.0)


def test_speed_histogram_bins() -> None:
    s = np.array([0.0, 0.099, 0.1, 1.55, 2.999, 3.0, 12.0, np.nan])
    h = speed_histogram(Speeds(s, s, s))
    assert len(h.counts) == 31 and h.edges[30] == 3.0 and h.edges[-1] == np.inf
    expected = np.zeros(31, int)
    expected[[0, 1, 15, 29, 30]] = [2, 1, 1, 1, 2]
    assert h.counts.tolist() == expected.tolist()


def test_visible_is_camera_in_view() -> None:
    rng = np.random.default_rng(3)
    f = 20
    p = FramePoses.from_arrays(K, LAT0, LON0, rng.uniform(-50, 50, f), rng.uniform(-50, 50, f), rng.uniform(20, 120, f),
                   rng.uniform(0, 360, f), rng.uniform(-90, -20, f), rng.uniform(-5, 5, f), 25.0)
    frame = rng.integers(1, f + 1, 5000)
    en = rng.uniform(-400, 400, (5000, 2))
    got = visible(p, frame, en, 0.0)
    expected = np.zeros(5000, bool)
    for fr in range(1, f + 1):
        sel = frame == fr
        uv, depth = project(K, p.pose(fr), np.column_stack([en[sel], np.zeros(sel.sum())]))
        expected[sel] = in_view(K, uv, depth)
    assert got.tolist() == expected.tolist()
    assert 0 < got.sum() < len(got)


def uniform_crowd(p: FramePoses, f: int, rng: np.random.Generator) -> GroundTracks:
    """Two people in every 2 m cell whose four corners are in view, one in each of two quadrants
    (jittered per frame): 2 / 4 m² = 0.5 persons/m² in every fully observed cell."""
    ce, cn = np.meshgrid(np.arange(-44, 44, 2.0), np.arange(-26, 26, 2.0))
    corners = [(0, 0), (2, 0), (0, 2), (2, 2)]
    full = np.all([visible(p, np.ones(ce.size, int), np.column_stack([ce.ravel() + dx, cn.ravel() + dy]))
                   for dx, dy in corners], axis=0)
    cells = np.column_stack([ce.ravel(), cn.ravel()])[full]
    base = np.concatenate([cells + 0.25, cells + 1.25])  # quadrants SW and NE of each cell
    n = len(base)
    frame = np.repeat(np.arange(1, f + 1), n)
    en = np.tile(base, (f, 1)) + rng.uniform(0, 0.5, (f * n, 2))
    return tracks(frame, np.tile(np.arange(n), f), en[:, 0], en[:, 1], p.fps, f)


def test_uniform_crowd_density_recovered_and_unseen_cells_are_nan() -> None:
    f = 10
    p = hover(f, fps=5.0)
    t = uniform_crowd(p, f, np.random.default_rng(0))
    g = density_grid(t, p, config=DensityConfig(extent_m=(-60.0, -40.0, 60.0, 40.0)))
    assert (g.cell_m, g.shape, g.east0_m, g.north0_m) == (2.0, (40, 60), -60.0, -40.0)
    ce = g.east0_m + g.cell_m * (np.arange(g.shape[1]) + 0.5)
    cn = g.north0_m + g.cell_m * (np.arange(g.shape[0]) + 0.5)
    e, n = np.meshgrid(ce, cn)
    full = (np.abs(e) + 1 < HALF_W) & (np.abs(n) + 1 < HALF_H)  # the whole cell inside the footprint
    assert full.sum() > 500
    np.testing.assert_allclose(g.density[full], 0.5, rtol=0.05)
    np.testing.assert_allclose(g.observed_s[full], f / p.fps)
    centre_out = (np.abs(e) > HALF_W) | (np.abs(n) > HALF_H)
    assert np.isnan(g.density[centre_out]).all() and (g.observed_s[centre_out] == 0).all()
    assert g.count[centre_out].sum() == 0


def test_default_extent_is_the_union_of_footprints() -> None:
    p = poses(np.r_[np.zeros(5), np.full(5, 100.0)], fps=5.0)
    g = density_grid(tracks([1], [1], [0.0], [0.0], 5.0, 10), p)
    assert g.east0_m == -42.0 and g.north0_m == -24.0
    assert g.shape == (24, math.ceil((100 + HALF_W + 42) / 2))


def test_camera_that_sees_a_cell_half_the_time() -> None:
    fps, f = 5.0, 20
    p = poses(np.r_[np.zeros(f // 2), np.full(f // 2, 500.0)], fps=fps)
    t = tracks([1], [1], [0.0], [0.0], fps, f)
    g = density_grid(t, p)
    i, j = int(-g.north0_m // 2), int(-g.east0_m // 2)  # the cell [0, 2) x [0, 2)
    assert g.observed_s[i, j] == pytest.approx(f / 2 / fps)
    assert g.observed_s[i, int((500 - g.east0_m) // 2)] == pytest.approx(f / 2 / fps)
    assert np.isnan(g.density[i, int((250 - g.east0_m) // 2)])  # between the two views: never seen

    sparse = density_grid(t, p, config=DensityConfig(coverage_budget=5000))  # every 4th frame
    assert sparse.sample_every > 1
    assert abs(sparse.observed_s[i, j] - f / 2 / fps) <= sparse.sample_every / fps
    assert sparse.observed_s.max() <= f / fps + 1e-9


def test_flow_is_the_mean_velocity_of_the_cell() -> None:
    fps, n = 10.0, 30
    frame = np.r_[1:n + 1, 1:n + 1]
    east = np.r_[np.arange(n) * 0.1, np.full(n, 11.0)]  # 1 m/s east near the origin; one standing at 11 m
    north = np.r_[np.full(n, 0.5), -np.arange(n) * 0.05 + 20]  # ... and one walking south at 0.5 m/s
    t = tracks(frame, np.r_[np.ones(n), np.full(n, 2)], east, north, fps)
    g = density_grid(t, hover(n, fps))
    r0 = int((0.5 - g.north0_m) // 2)
    seen = g.count[r0] > 0
    np.testing.assert_allclose(g.flow_east_mps[r0][seen], 1.0, atol=1e-9)
    np.testing.assert_allclose(g.flow_north_mps[r0][seen], 0.0, atol=1e-9)
    south = g.count > 0
    south[: int((18 - g.north0_m) // 2)] = False  # the rows the second walker crosses, 20 m down to 18.55 m
    np.testing.assert_allclose(g.flow_north_mps[south], -0.5, atol=1e-9)
    np.testing.assert_allclose(g.flow_east_mps[south], 0.0, atol=1e-9)
    assert np.isnan(g.flow_east_mps[g.count == 0]).all()


def test_rings_are_closed_ccw_wgs84_cells() -> None:
    g = density_grid(tracks([1], [1], [0.0], [0.0], 5.0, 2), hover(2, 5.0))
    rings = g.rings()
    assert rings.shape == (g.shape[0] * g.shape[1], 5, 2)
    assert np.array_equal(rings[:, 0], rings[:, 4])
    x, y = rings[:, :4, 0], rings[:, :4, 1]
    assert np.all(np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1) > 0)  # counter-clockwise
    e, n, _ = pymap3d.geodetic2enu(rings[0, 0, 1], rings[0, 0, 0], 0.0, LAT0, LON0, 0.0)  # [lon, lat] order
    assert (e, n) == (pytest.approx(g.east0_m, abs=1e-6), pytest.approx(g.north0_m, abs=1e-6))
    e, n, _ = pymap3d.geodetic2enu(rings[0, 2, 1], rings[0, 2, 0], 0.0, LAT0, LON0, 0.0)
    assert (e, n) == (pytest.approx(g.east0_m + 2, abs=1e-6), pytest.approx(g.north0_m + 2, abs=1e-6))
    mask = np.zeros(g.shape, bool)
    mask[3, 5] = True
    assert g.rings(mask).shape == (1, 5, 2)


def test_too_many_cells_grow_the_cell_by_whole_multiples() -> None:
    g = density_grid(tracks([1], [1], [0.0], [0.0], 5.0, 2), hover(2, 5.0), config=DensityConfig(max_cells=100))
    assert g.cell_m % 2.0 == 0 and g.cell_m > 2.0
    assert g.shape[0] * g.shape[1] <= 100


@pytest.mark.parametrize(("t", "message"), [
    pytest.param(tracks([3], [1], [0.0], [0.0], 25.0, 2), "outside the video", id="frame-past-the-end"),
    pytest.param(tracks([1, 1], [1, 1], [0.0, 1.0], [0.0, 0.0], 25.0, 2), "two points in frame 1", id="duplicate"),
    pytest.param(tracks([1], [1], [0.0], [0.0], 25.0, 9), "3 poses", id="video-longer-than-telemetry"),
])
def test_inconsistent_inputs_are_refused(t: GroundTracks, message: str) -> None:
    with pytest.raises(InputError, match=message):
        density_grid(t, hover(3))


def test_other_origin_is_refused() -> None:
    p = FramePoses.from_arrays(K, LAT0 + 0.01, LON0, *(np.zeros(2) for _ in range(2)), np.full(2, 60.0), np.zeros(2),
                   np.full(2, -90.0), np.zeros(2), 25.0)
    with pytest.raises(InputError, match="origin"):
        density_grid(tracks([1], [1], [0.0], [0.0], 25.0, 2), p)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), cell=st.sampled_from([1.0, 2.0, 5.0]), budget=st.sampled_from([10**4, 10**7]))
def test_density_times_area_and_time_gives_back_person_seconds(seed: int, cell: float, budget: int) -> None:
    rng = np.random.default_rng(seed)
    f, fps, n = 12, 4.0, 300
    p = poses(np.cumsum(rng.uniform(0, 8, f)), np.cumsum(rng.uniform(-3, 3, f)), rng.uniform(0, 360, f), fps=fps)
    frame = rng.integers(1, f + 1, n)
    en = np.column_stack([p.east_m[frame - 1], p.north_m[frame - 1]]) + rng.uniform(-30, 30, (n, 2))
    t = tracks(frame, np.arange(n), en[:, 0], en[:, 1], fps, f)
    g = density_grid(t, p, config=DensityConfig(cell_m=cell, coverage_budget=budget))
    seen = g.observed_s > 0
    assert np.isnan(g.density[~seen]).all() and np.isfinite(g.density[seen]).all()
    np.testing.assert_allclose(np.sum(g.density[seen] * g.cell_m**2 * g.observed_s[seen]), g.person_s[seen].sum())
    assert g.count.sum() == n  # everyone is inside the union of the footprints
    assert g.observed_s.max() <= f / fps + 1e-9


def test_no_points_gives_zeros_and_nan_not_errors() -> None:
    z = np.zeros(0)
    t = GroundTracks(z.astype(np.int64), z.astype(np.int64), z, z, z, z, z, 25.0, 5, LAT0, LON0)
    assert count_people(t).per_frame.tolist() == [0] * 5 and count_people(t).unique == 0
    assert speed_histogram(ground_speeds(t)).counts.sum() == 0
    g = density_grid(t, hover(5))
    assert g.count.sum() == 0 and np.all(g.density[g.observed_s > 0] == 0) and np.isnan(g.flow_east_mps).all()


@pytest.mark.parametrize("height", [0.0, 1.7])
def test_a_moving_low_camera_sees_heads_and_cells_on_the_same_plane(height: float) -> None:
    """A camera at 30 m drifting east over a 0.5 persons/m² crowd, people tracked while their head
    (at ``height``) is in the image: density comes back at 0.5 in every cell seen for at least half
    the time it could be, since the time in view is judged on the plane the points were found on."""
    f, fps, step = 60, 5.0, 0.5
    p = poses(np.arange(f) * step, fps=fps, alt=30.0)
    ce, cn = np.meshgrid(np.arange(-40, 70, 2.0), np.arange(-20, 20, 2.0))
    cells = np.column_stack([ce.ravel(), cn.ravel()])
    people = np.concatenate([cells + 0.5, cells + 1.5])  # two per 4 m² cell, one in each of two quadrants
    frame = np.repeat(np.arange(1, f + 1), len(people))
    en = np.tile(people, (f, 1))
    seen = visible(p, frame, en, height)
    t = tracks(frame[seen], np.tile(np.arange(len(people)), f)[seen], en[seen, 0], en[seen, 1], fps, f)
    t = GroundTracks(*(getattr(t, k) for k in ("frame", "track_id", "east_m", "north_m", "lat", "lon", "score")),
                     fps, f, LAT0, LON0, height)
    g = density_grid(t, p, config=DensityConfig(extent_m=(-40.0, -20.0, 70.0, 20.0)))
    well_seen = g.observed_s >= 0.5 * np.nanmax(g.observed_s)
    assert well_seen.sum() > 100
    np.testing.assert_allclose(g.density[well_seen], 0.5, rtol=0.06)
