"""Ground analytics at scale: 2,000 tracks over 10,000 frames, seconds per function.

Scene: a nadir camera at 60 m (1920 x 1080, HFOV 69 deg, 25 fps) drifting at 0.3 m/s along a
slowly turning heading (0.02 deg per frame), and 2,000 people, each tracked for 600-3,000 frames
from a random start, milling about at 0.3-1.5 m/s with a wandering heading; only points in view
are kept, as the tracker would. Timed (best of ``--repeat``): ``ground_tracks`` (the points'
pixels back onto the ground and into WGS84), ``count_people``, ``ground_speeds``,
``speed_histogram``, ``density_grid`` (2 m cells, default coverage budget), ``count_lines`` over 4
lines and ``zone_stats`` over 3 zones.

Usage::

    python benchmarks/geo_speed.py [--tracks 2000] [--frames 10000] [--repeat 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np
import pymap3d

from crowdtrack._arrays import concat_ranges
from crowdtrack.geo.analytics import count_people, ground_speeds, speed_histogram, visible
from crowdtrack.geo.camera import Intrinsics
from crowdtrack.geo.density import density_grid
from crowdtrack.geo.georef import FramePoses, GroundTracks, ground_to_pixel, ground_tracks
from crowdtrack.geo.lines import CountingLine, Zone, count_lines, zone_stats

LAT0, LON0, FPS = 52.4064, 16.9252, 25.0
T = TypeVar("T")


def camera(frames: int) -> FramePoses:
    heading = 0.02 * np.arange(frames)
    step = 0.3 / FPS
    east = np.cumsum(step * np.sin(np.radians(heading)))
    north = np.cumsum(step * np.cos(np.radians(heading)))
    return FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), LAT0, LON0, east, north, np.full(frames,
        60.0),
                      heading, np.full(frames, -90.0), np.zeros(frames), FPS)


def people(poses: FramePoses, n_tracks: int, rng: np.random.Generator) -> GroundTracks:
    frames = len(poses)
    length = rng.integers(600, 3000, n_tracks)
    start = rng.integers(0, frames - length + 1)
    idx = concat_ranges(start, start + length)  # 0-based frame of every point, track after track
    tid = np.repeat(np.arange(n_tracks), length)
    first = np.r_[0, np.cumsum(length)[:-1]]

    def per_track_cumsum(x: np.ndarray) -> np.ndarray:
        c = np.cumsum(x)
        return c - np.repeat(c[first] - x[first], length)

    heading = rng.uniform(0, 2 * np.pi, n_tracks)[tid] + per_track_cumsum(rng.normal(0, 0.05, len(idx)))
    speed = rng.uniform(0.3, 1.5, n_tracks)[tid] / FPS
    east0 = poses.east_m[start] + rng.uniform(-30, 30, n_tracks)
    north0 = poses.north_m[start] + rng.uniform(-15, 15, n_tracks)
    east = east0[tid] + per_track_cumsum(speed * np.sin(heading)) + rng.normal(0, 0.05, len(idx))
    north = north0[tid] + per_track_cumsum(speed * np.cos(heading)) + rng.normal(0, 0.05, len(idx))
    keep = visible(poses, idx + 1, np.column_stack([east, north]), 1.7)
    frame, tid, east, north = idx[keep] + 1, tid[keep], east[keep], north[keep]
    order = np.lexsort((tid, frame))
    frame, tid, east, north = frame[order], tid[order], east[order], north[order]
    lat, lon, _ = pymap3d.enu2geodetic(east, north, np.zeros(len(east)), LAT0, LON0, 0.0)
    return GroundTracks(frame, tid, east, north, lat, lon, np.ones(len(east)), FPS, frames, LAT0, LON0, 1.7)


def ll(e: float, n: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def best(fn: Callable[[], T], repeat: int) -> tuple[float, T]:
    times = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=int, default=2000)
    parser.add_argument("--frames", type=int, default=10000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    poses = camera(args.frames)
    tracks = people(poses, args.tracks, np.random.default_rng(args.seed))
    mid = args.frames // 2
    ce, cn = float(poses.east_m[mid]), float(poses.north_m[mid])
    lines = [CountingLine(f"line {k}", ll(ce + dx - 10, cn + dy), ll(ce + dx + 10, cn + dy))
             for k, (dx, dy) in enumerate([(0, 0), (20, 10), (-20, -10), (0, 300)])]
    zones = [Zone(f"zone {k}", tuple(ll(ce + dx + x, cn + dy + y) for x, y in ((0, 0), (15, 0), (15, 10), (0, 10))))
             for k, (dx, dy) in enumerate([(0, 0), (-30, 5), (200, 200)])]
    print(f"{len(tracks):,} points of {len(np.unique(tracks.track_id)):,} tracks over {args.frames:,} frames")
    uv = ground_to_pixel(poses, tracks.frame, np.column_stack([tracks.east_m, tracks.north_m]), 1.7)
    t, back = best(lambda: ground_tracks(tracks.frame, tracks.track_id, uv, tracks.score, poses), args.repeat)
    print(f"ground_tracks     {t:6.2f} s  (pixels -> ground -> WGS84; largest error "
          f"{np.abs(back.east_m - tracks.east_m).max():.1e} m)")
    t, _ = best(lambda: count_people(tracks), args.repeat)
    print(f"count_people      {t:6.2f} s")
    t, speeds = best(lambda: ground_speeds(tracks), args.repeat)
    print(f"ground_speeds     {t:6.2f} s")
    t, _ = best(lambda: speed_histogram(speeds), args.repeat)
    print(f"speed_histogram   {t:6.2f} s")
    t, grid = best(lambda: density_grid(tracks, poses, speeds), args.repeat)
    print(f"density_grid      {t:6.2f} s  ({grid.shape[0]} x {grid.shape[1]} cells of {grid.cell_m:g} m, "
          f"coverage every {grid.sample_every} frames)")
    t, counts = best(lambda: count_lines(tracks, poses, lines), args.repeat)
    print(f"count_lines       {t:6.2f} s  ({len(lines)} lines; in/out "
          f"{', '.join(f'{c.in_total}/{c.out_total}' for c in counts)})")
    t, stats = best(lambda: zone_stats(tracks, poses, zones), args.repeat)
    print(f"zone_stats        {t:6.2f} s  ({len(zones)} zones; visitors "
          f"{', '.join(str(z.unique_visitors) for z in stats)})")


if __name__ == "__main__":
    main()
