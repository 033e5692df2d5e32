"""Crowd analytics on the ground: head counts, walking speeds, and a density grid in persons per m².

A drone that moves sees every patch of ground for a different time, so a heat map of raw counts
shows where the camera looked, not where people were. The density grid divides the person-seconds
seen in each cell by the seconds that cell was in view (its centre projects inside the image), and
cells never seen are NaN rather than 0 ("no one there" and "never looked" must stay apart).

Everything works on whole arrays of a :class:`~crowdtrack.geo.georef.GroundTracks` at once: speeds
from one sort by (track, frame) and two ``searchsorted`` calls, coverage from per-frame plane
homographies over (sampled frame, cell) pairs inside each frame's footprint. Measured by
``python benchmarks/geo_speed.py`` (2,000 tracks over 10,000 frames, 1.9 M points; a nadir camera
at 60 m drifting and turning; one process on a 2-core AMD EPYC VM): ``count_people`` 0.05 s,
``ground_speeds`` 0.3 s, ``speed_histogram`` 0.05 s, ``density_grid`` 1.1 s (64 x 80 cells of 2 m,
coverage from every frame: 1.6e7 (frame, cell) pairs). With ``--tracks 5000`` (4.7 M points): 0.14 s,
0.94 s, 0.14 s and 1.2 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from crowdtrack._arrays import concat_ranges
from crowdtrack.errors import ConfigError, InputError, require
from crowdtrack.geo.georef import FramePoses, GroundTracks, footprints, rotations

#: (sampled frame, cell) pairs projected per chunk of the coverage pass: bounds its memory (~0.5 GB).
_CHUNK_PAIRS = 4_000_000


def check_tracks(tracks: GroundTracks, poses: FramePoses | None = None) -> None:
    """Refuse tracks whose frames fall outside ``1..num_frames`` or outside the poses, or whose ENU
    origin is not the poses' one (their metres would not be the same metres).

    Raises:
        InputError: naming the first inconsistency.

    >>> check_tracks(GroundTracks(*(np.array([v]) for v in (3, 1, 0.0, 0.0, 52.0, 17.0, 1.0)), 25.0, 2, 52.0, 17.0))
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: tracks: frames 3..3 outside the video's 1..2
    """
    n = len(tracks.frame)
    for name in ("track_id", "east_m", "north_m"):
        if np.shape(getattr(tracks, name)) != (n,):
            raise InputError("tracks", f"{name} has shape {np.shape(getattr(tracks, name))}, expected ({n},)")
    if not tracks.fps > 0:
        raise InputError("tracks", f"fps must be > 0, got {tracks.fps}")
    if n and (tracks.frame.min() < 1 or tracks.frame.max() > tracks.num_frames):
        raise InputError("tracks", f"frames {tracks.frame.min()}..{tracks.frame.max()} outside the video's "
                                   f"1..{tracks.num_frames}")
    if poses is None:
        return
    if len(poses) < tracks.num_frames:
        raise InputError("poses", f"{len(poses)} poses for a video of {tracks.num_frames} frames")
    if abs(poses.origin_lat - tracks.origin_lat) > 1e-9 or abs(poses.origin_lon - tracks.origin_lon) > 1e-9:
        raise InputError("tracks", f"ENU origin ({tracks.origin_lat}, {tracks.origin_lon}) is not the poses' "
                                   f"({poses.origin_lat}, {poses.origin_lon})")


def track_order(tracks: GroundTracks) -> np.ndarray:
    """(P,) indices that sort the points by track id, then frame (each track becomes one run).

    Raises:
        InputError: when a track holds two points in one frame (speeds would divide by zero).

    >>> t = GroundTracks(np.array([1, 1, 2]), np.array([7, 3, 7]), *(np.zeros(3) for _ in range(5)), 25.0, 2, 0.0, 0.0)
    >>> track_order(t).tolist()
    [1, 0, 2]
    """
    frame, tid = tracks.frame, tracks.track_id
    if len(frame) < 2 or np.all(frame[1:] >= frame[:-1]):
        order = np.argsort(tid, kind="stable")  # already by frame: a stable sort by id is enough, and faster
    else:
        order = np.lexsort((frame, tid))
    t, f = tid[order], frame[order]
    same = (t[1:] == t[:-1]) & (f[1:] == f[:-1])
    if np.any(same):
        k = int(np.flatnonzero(same)[0])
        raise InputError("tracks", f"track {t[k]} has two points in frame {f[k]}")
    return order


def plane_homographies(poses: FramePoses, height_m: float = 0.0) -> np.ndarray:
    """(F, 3, 3) maps from ``(east, north, 1)`` on the plane ``up = height_m`` to homogeneous pixels,
    the batched :func:`crowdtrack.geo.camera.plane_homography`; the third coordinate is the depth
    along the optical axis (K's last row is ``0 0 1``), so its sign says "in front of the camera".

    >>> from crowdtrack.geo.camera import Intrinsics, Pose, plane_homography
    >>> k = Intrinsics.from_hfov(1920, 1080, 69.0)
    >>> p = FramePoses(k, 52.0, 17.0, *(np.array([v]) for v in (3.0, -2.0, 60.0, 30.0, -60.0, 1.0)), fps=25.0)
    >>> bool(np.allclose(plane_homographies(p)[0], plane_homography(k, p.pose(1))))
    True
    """
    r_t = rotations(poses.heading_deg, poses.pitch_deg, poses.roll_deg).transpose(0, 2, 1)
    rel = np.column_stack([-poses.east_m, -poses.north_m, height_m - poses.alt_m])
    offset = np.einsum("fij,fj->fi", r_t, rel)
    return poses.intr.matrix @ np.stack([r_t[:, :, 0], r_t[:, :, 1], offset], axis=2)


def visible(poses: FramePoses, frame: np.ndarray, east_north: np.ndarray, height_m: float = 0.0,
            homographies: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: ground points (N, 2) at ``height_m`` are in front of the camera and inside the image
    of 1-based frames ``frame`` (N,), like :func:`crowdtrack.geo.camera.in_view`.

    Pass ``homographies`` (:func:`plane_homographies` for the same height) when calling repeatedly.

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.zeros(1), np.zeros(1),
    ...                np.full(1, 60.0), np.zeros(1), np.full(1, -90.0), np.zeros(1), fps=25.0)
    >>> visible(p, np.array([1, 1]), np.array([[41.0, 0.0], [42.0, 0.0]])).tolist()
    [True, False]
    """
    h = plane_homographies(poses, height_m) if homographies is None else homographies
    i = np.asarray(frame, dtype=np.int64) - 1
    e, n = east_north[:, 0], east_north[:, 1]
    hf = h.reshape(len(h), 9)
    u, v, w = (hf[i, 3 * r] * e + hf[i, 3 * r + 1] * n + hf[i, 3 * r + 2] for r in range(3))
    width, height = poses.intr.width, poses.intr.height
    return (w > 0) & (u >= 0) & (u < width * w) & (v >= 0) & (v < height * w)  # u / w in [0, W), w > 0


def observed_share(poses: FramePoses, samples: np.ndarray, num_frames: int) -> np.ndarray:
    """(num_frames,) share of the ground points ``samples`` (S, 2) in view in each frame: how much of
    a counting line or zone the camera watched (a line outside the image counts nobody).

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.array([0.0, 500.0]), np.zeros(2),
    ...                np.full(2, 60.0), np.zeros(2), np.full(2, -90.0), np.zeros(2), fps=25.0)
    >>> observed_share(p, np.array([[0.0, 0.0], [100.0, 0.0]]), 2).tolist()
    [0.5, 0.0]
    """
    h = plane_homographies(poses, 0.0)
    s = len(samples)
    share = np.zeros(num_frames)
    step = max(1, _CHUNK_PAIRS // max(s, 1))
    for start in range(0, num_frames, step):
        frames = np.arange(start, min(start + step, num_frames)) + 1
        seen = visible(poses, np.repeat(frames, s), np.tile(samples, (len(frames), 1)), 0.0, h)
        share[frames - 1] = seen.reshape(len(frames), s).mean(axis=1)
    return share


@dataclass(frozen=True, slots=True, eq=False)
class PeopleCounts:
    """How many people the tracks show.

    Attributes:
        per_frame: (F,) points (confirmed tracks) in each frame 1..F.
        unique: distinct track ids over the video: an upper bound on distinct people, since an id
            switch splits one person into two tracks.
    """

    per_frame: np.ndarray
    unique: int

    @property
    def peak(self) -> int:
        """The most people in one frame."""
        return int(self.per_frame.max()) if len(self.per_frame) else 0


def count_people(tracks: GroundTracks) -> PeopleCounts:
    """People per frame and distinct tracks.

    >>> t = GroundTracks(np.array([1, 1, 3]), np.array([4, 9, 4]), *(np.zeros(3) for _ in range(5)), 25.0, 3, 0.0, 0.0)
    >>> c = count_people(t)
    >>> c.per_frame.tolist(), c.unique, c.peak
    ([2, 0, 1], 2, 2)
    """
    check_tracks(tracks)
    per_frame = np.bincount(np.asarray(tracks.frame, dtype=np.int64) - 1, minlength=tracks.num_frames)
    return PeopleCounts(per_frame, int(len(np.unique(tracks.track_id))))


@dataclass(frozen=True, slots=True)
class SpeedConfig:
    """How ground speeds are smoothed.

    Attributes:
        window_s: the centred difference spans this long (half before, half after the point; less
            at a track's ends). Positions jitter by tens of centimetres frame to frame, so a
            one-frame difference at 25 fps would turn 0.2 m of noise into 5 m/s.
    """

    window_s: float = 1.0

    def __post_init__(self) -> None:
        require(self, ("window_s",), lambda v: v > 0, "> 0")


@dataclass(frozen=True, slots=True, eq=False)
class Speeds:
    """Per-point ground velocity, in the tracks' point order.

    Attributes:
        east_mps, north_mps: (P,) velocity, m/s; NaN for points of one-point tracks.
        speed_mps: (P,) its length.
    """

    east_mps: np.ndarray
    north_mps: np.ndarray
    speed_mps: np.ndarray


def ground_speeds(tracks: GroundTracks, config: SpeedConfig = SpeedConfig()) -> Speeds:
    """Velocity of every point from its track's positions ``window_s / 2`` before and after it.

    All tracks at once: points sorted by (track, frame) get the key ``rank * M + frame``, and two
    ``searchsorted`` calls find each window's first and last point without leaving the track. A
    point with no neighbour within the window (a gap) uses its track's adjacent points instead.

    >>> t = GroundTracks(np.array([1, 1, 2, 3]), np.array([1, 2, 1, 1]), np.array([0.0, 5.0, 0.1, 0.2]),
    ...                  np.zeros(4), *(np.zeros(4) for _ in range(3)), 10.0, 3, 0.0, 0.0)
    >>> ground_speeds(t, SpeedConfig(window_s=0.2)).speed_mps.round(6).tolist()
    [1.0, nan, 1.0, 1.0]
    """
    check_tracks(tracks)
    p = len(tracks)
    order = track_order(tracks)
    tid, fr = tracks.track_id[order], np.asarray(tracks.frame, dtype=np.int64)[order]
    east, north = tracks.east_m[order], tracks.north_m[order]
    first = np.r_[True, tid[1:] != tid[:-1]] if p else np.zeros(0, bool)
    half = max(1, round(config.window_s * tracks.fps / 2))
    key = (np.cumsum(first) - 1) * (tracks.num_frames + half + 1) + fr  # windows never reach the next track
    lo = np.searchsorted(key, key - half, "left")
    hi = np.searchsorted(key, key + half, "right") - 1
    idx = np.arange(p)
    lo = np.where(~first, np.minimum(lo, idx - 1), lo)
    hi = np.where(np.r_[~first[1:], False], np.maximum(hi, idx + 1), hi)
    dt = (fr[hi] - fr[lo]) / tracks.fps
    with np.errstate(divide="ignore", invalid="ignore"):
        ve = np.where(dt > 0, (east[hi] - east[lo]) / dt, np.nan)
        vn = np.where(dt > 0, (north[hi] - north[lo]) / dt, np.nan)
    out_e, out_n = np.empty(p), np.empty(p)
    out_e[order], out_n[order] = ve, vn
    return Speeds(out_e, out_n, np.hypot(out_e, out_n))


@dataclass(frozen=True, slots=True, eq=False)
class SpeedHistogram:
    """Points per speed bin.

    Attributes:
        edges: (B + 1,) bin edges, m/s; the last bin is ``[max, inf)`` (runners, tracking glitches).
        counts: (B,) points in each bin (divide by fps for person-seconds); NaN speeds are left out.
    """

    edges: np.ndarray
    counts: np.ndarray


def speed_histogram(speeds: Speeds, step_mps: float = 0.1, max_mps: float = 3.0) -> SpeedHistogram:
    """Histogram of ``speeds.speed_mps`` in ``step_mps`` bins from 0 to ``max_mps``, plus an overflow bin.

    >>> s = np.array([0.05, 0.1, 2.95, 7.0, np.nan])
    >>> h = speed_histogram(Speeds(s, s * 0, s))
    >>> len(h.edges), float(h.edges[-1]), h.counts[[0, 1, 29, 30]].tolist(), int(h.counts.sum())
    (32, inf, [1, 1, 1, 1], 4)
    """
    if not (step_mps > 0 and max_mps > 0):
        raise InputError("speed_histogram", f"step and max must be > 0, got {step_mps}, {max_mps}")
    n = math.ceil(max_mps / step_mps - 1e-9)
    edges = np.append(np.round(np.arange(n + 1) * step_mps, 12), np.inf)
    v = speeds.speed_mps[np.isfinite(speeds.speed_mps)]
    counts = np.bincount(np.searchsorted(edges, v, "right") - 1, minlength=n + 1)
    return SpeedHistogram(edges, counts)


@dataclass(frozen=True, slots=True)
class DensityConfig:
    """The density grid.

    Attributes:
        cell_m: cell side, m (2 m: a few people per cell at crowd densities, well above position noise).
        max_cells: when the footprints' extent needs more cells, the side grows by whole multiples
            of ``cell_m`` until it fits (an oblique view reaching 1 km would otherwise ask for 10⁶).
        coverage_budget: at most this many (frame, cell) pairs are projected to find when each cell
            was in view; coverage is evaluated on every k-th frame, k as small as this allows.
        extent_m: (east_min, north_min, east_max, north_max) in the tracks' ENU metres, instead of
            the union of the footprints (to share one grid between runs).
    """

    cell_m: float = 2.0
    max_cells: int = 250_000
    coverage_budget: int = 20_000_000
    extent_m: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        require(self, ("cell_m", "max_cells", "coverage_budget"), lambda v: v > 0, "> 0")
        if self.extent_m is not None and not (self.extent_m[0] < self.extent_m[2] and
                                              self.extent_m[1] < self.extent_m[3]):
            raise ConfigError("extent_m", f"must be (east_min, north_min, east_max, north_max), got {self.extent_m}")


@dataclass(frozen=True, slots=True, eq=False)
class DensityGrid:
    """Persons per m² and flow on a metric ENU grid; arrays are (rows, cols) = (north, east), row 0
    southmost: cell (i, j) covers east ``[east0_m + j c, east0_m + (j + 1) c)`` and north likewise.

    Attributes:
        origin_lat, origin_lon: WGS84 of the ENU origin.
        east0_m, north0_m: south-west corner of cell (0, 0), m.
        cell_m: cell side actually used, m (see ``DensityConfig.max_cells``).
        count: points (person-frames) in each cell.
        person_s: ``count / fps``, person-seconds.
        observed_s: seconds each cell's centre was in view (from every ``sample_every``-th frame).
        density: ``person_s / (cell_m² observed_s)``, persons/m²; NaN where ``observed_s`` is 0.
        flow_east_mps, flow_north_mps: mean velocity of the cell's points; NaN without one.
        sample_every: the k of the coverage pass.
    """

    origin_lat: float
    origin_lon: float
    east0_m: float
    north0_m: float
    cell_m: float
    count: np.ndarray
    person_s: np.ndarray
    observed_s: np.ndarray
    density: np.ndarray
    flow_east_mps: np.ndarray
    flow_north_mps: np.ndarray
    sample_every: int

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.count.shape  # type: ignore[return-value]

    def rings(self, mask: np.ndarray | None = None) -> np.ndarray:
        """(N, 5, 2) closed counter-clockwise WGS84 ``[lon, lat]`` rings of the cells where ``mask``
        (rows, cols) holds (default: observed cells), in row-major order like ``density[mask]``.

        >>> g = DensityGrid(52.0, 17.0, 0.0, 0.0, 2.0, *(np.ones((1, 2)) for _ in range(6)), 1)
        >>> r = g.rings()
        >>> r.shape, bool(np.all(r[:, 0] == r[:, 4])), bool(r[0, 1, 0] > r[0, 0, 0] and r[0, 2, 1] > r[0, 1, 1])
        ((2, 5, 2), True, True)
        """
        mask = self.observed_s > 0 if mask is None else mask
        rows, cols = self.shape
        ce = self.east0_m + self.cell_m * np.arange(cols + 1)
        cn = self.north0_m + self.cell_m * np.arange(rows + 1)
        e, n = np.meshgrid(ce, cn)
        lat, lon = pymap3d.enu2geodetic(e, n, np.zeros_like(e), self.origin_lat, self.origin_lon, 0.0)[:2]
        i, j = np.nonzero(mask)
        corners = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j), (i, j)]  # SW SE NE NW SW: east = x, north = y
        return np.stack([np.stack([lon[a, b], lat[a, b]], axis=1) for a, b in corners], axis=1)


def density_grid(tracks: GroundTracks, poses: FramePoses, speeds: Speeds | None = None,
                 config: DensityConfig = DensityConfig()) -> DensityGrid:
    """Persons per m² per cell, normalised by how long the camera saw each cell, and mean flow.

    The extent is the union of the frames' footprints (``config.extent_m`` overrides it); points
    outside it are left out. Cells cut by the image border are biased by their unseen part, since
    a cell counts as seen when its centre is. ``speeds`` defaults to :func:`ground_speeds`.

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, *(np.zeros(2) for _ in range(2)),
    ...                np.full(2, 60.0), np.zeros(2), np.full(2, -90.0), np.zeros(2), fps=1.0)
    >>> t = GroundTracks(np.array([1, 2]), np.array([5, 5]), np.array([0.5, 1.5]), np.array([0.5, 0.5]),
    ...                  *(np.zeros(2) for _ in range(3)), 1.0, 2, 52.0, 17.0)
    >>> g = density_grid(t, p)
    >>> i, j = int(-g.north0_m // 2), int(-g.east0_m // 2)
    >>> int(g.count[i, j]), float(g.observed_s[i, j]), float(g.density[i, j]), float(g.flow_east_mps[i, j])
    (2, 2.0, 0.25, 1.0)
    """
    check_tracks(tracks, poses)
    speeds = ground_speeds(tracks) if speeds is None else speeds
    f = tracks.num_frames
    fp = footprints(_first(poses, f))
    e0, n0, cell, rows, cols = _grid_geometry(fp, config)
    observed, k = _coverage(poses, fp, (e0, n0, cell, rows, cols), config.coverage_budget, f)
    observed_s = (observed / tracks.fps).reshape(rows, cols)

    j = np.floor((tracks.east_m - e0) / cell)
    i = np.floor((tracks.north_m - n0) / cell)
    inside = (j >= 0) & (j < cols) & (i >= 0) & (i < rows)  # NaN positions fail every comparison
    flat = (i[inside] * cols + j[inside]).astype(np.int64)
    count = np.bincount(flat, minlength=rows * cols).reshape(rows, cols)
    ve, vn = speeds.east_mps[inside], speeds.north_mps[inside]
    ok = np.isfinite(ve) & np.isfinite(vn)
    moving = np.bincount(flat[ok], minlength=rows * cols).reshape(rows, cols)
    with np.errstate(divide="ignore", invalid="ignore"):
        flow_e = np.bincount(flat[ok], weights=ve[ok], minlength=rows * cols).reshape(rows, cols) / moving
        flow_n = np.bincount(flat[ok], weights=vn[ok], minlength=rows * cols).reshape(rows, cols) / moving
        person_s = count / tracks.fps
        density = np.where(observed_s > 0, person_s / (cell * cell * observed_s), np.nan)
    return DensityGrid(tracks.origin_lat, tracks.origin_lon, e0, n0, cell, count, person_s, observed_s, density,
                       flow_e, flow_n, k)


def _first(poses: FramePoses, f: int) -> FramePoses:
    """The poses of frames 1..f (telemetry may run past the video)."""
    if len(poses) == f:
        return poses
    return FramePoses(poses.intr, poses.origin_lat, poses.origin_lon, poses.east_m[:f], poses.north_m[:f],
                      poses.alt_m[:f], poses.heading_deg[:f], poses.pitch_deg[:f], poses.roll_deg[:f], poses.fps)


def _grid_geometry(fp: np.ndarray, config: DensityConfig) -> tuple[float, float, float, int, int]:
    """South-west corner, cell side, rows and columns: the extent snapped outwards to whole cells."""
    if config.extent_m is not None:
        lo_e, lo_n, hi_e, hi_n = config.extent_m
    else:
        lo_e, lo_n = fp[..., 0].min(), fp[..., 1].min()
        hi_e, hi_n = fp[..., 0].max(), fp[..., 1].max()
    cell = config.cell_m
    while True:
        e0, n0 = math.floor(lo_e / cell) * cell, math.floor(lo_n / cell) * cell
        cols, rows = max(1, math.ceil((hi_e - e0) / cell)), max(1, math.ceil((hi_n - n0) / cell))
        if rows * cols <= config.max_cells:
            return e0, n0, cell, rows, cols
        cell = config.cell_m * math.ceil(cell / config.cell_m * math.sqrt(rows * cols / config.max_cells) + 1e-9)


def _coverage(poses: FramePoses, fp: np.ndarray, grid: tuple[float, float, float, int, int], budget: int,
              f: int) -> tuple[np.ndarray, int]:
    """(cells,) frames each cell centre was in view, and the sampling step k.

    Frames are taken in blocks of k, each represented by its middle frame and weighted by the
    block's length; only the cells inside a frame's footprint bounding box are projected.
    """
    e0, n0, cell, rows, cols = grid

    def span(lo: np.ndarray, hi: np.ndarray, origin: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        first = np.clip(np.ceil((lo - origin) / cell - 0.5), 0, n).astype(np.int64)  # centres inside [lo, hi]
        stop = np.clip(np.floor((hi - origin) / cell - 0.5) + 1, 0, n).astype(np.int64)
        return first, np.maximum(stop, first)

    c0, c1 = span(fp[..., 0].min(1), fp[..., 0].max(1), e0, cols)
    r0, r1 = span(fp[..., 1].min(1), fp[..., 1].max(1), n0, rows)
    pairs = (c1 - c0) * (r1 - r0)
    k = max(1, math.ceil(int(pairs.sum()) / budget))
    starts = np.arange(0, f, k)
    lengths = np.minimum(k, f - starts)
    sampled = starts + (lengths - 1) // 2
    h = plane_homographies(_first(poses, f), 0.0)
    observed = np.zeros(rows * cols)
    bounds = np.searchsorted(np.cumsum(pairs[sampled]), np.arange(_CHUNK_PAIRS, int(pairs[sampled].sum()),
                                                                  _CHUNK_PAIRS))
    for chunk in np.split(np.arange(len(sampled)), bounds):
        s = sampled[chunk]
        row_of = np.repeat(np.arange(len(s)), r1[s] - r0[s])  # one entry per (frame, row) ...
        row = concat_ranges(r0[s], r1[s])
        widths = (c1[s] - c0[s])[row_of]
        pair_row = np.repeat(np.arange(len(row)), widths)  # ... then per (frame, row, col)
        col = concat_ranges(c0[s][row_of], c1[s][row_of])
        frame = s[row_of[pair_row]] + 1
        r = row[pair_row]
        centre = np.column_stack([e0 + (col + 0.5) * cell, n0 + (r + 0.5) * cell])
        seen = visible(poses, frame, centre, 0.0, h)
        observed += np.bincount((r * cols + col)[seen], weights=lengths[chunk][row_of[pair_row]][seen],
                                minlength=rows * cols)
    return observed, k
