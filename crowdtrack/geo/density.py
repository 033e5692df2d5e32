"""The density grid: persons per m² on a metric grid, normalised by how long each cell was in view.

A drone that moves sees every patch of ground for a different time, so a heat map of raw counts
shows where the camera looked, not where people were. The grid divides the person-seconds seen in
each cell by the seconds that cell was in view (its centre projects inside the image), and cells
never seen are NaN rather than 0 ("no one there" and "never looked" must stay apart). Coverage
comes from per-frame plane homographies over (sampled frame, cell) pairs inside each frame's
footprint. ``python benchmarks/geo_speed.py`` (2,000 tracks over 10,000 frames, 1.9 M points):
1.1-1.7 s for 64 x 80 cells of 2 m, coverage from every frame (1.6e7 (frame, cell) pairs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import concat_ranges
from crowdtrack.errors import ConfigError, require
from crowdtrack.geo.analytics import CHUNK_PAIRS, Speeds, check_tracks, ground_speeds, plane_homographies, visible
from crowdtrack.geo.georef import FramePoses, GroundTracks, footprints, lon_lat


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
        ll = lon_lat(np.stack(np.meshgrid(ce, cn), axis=-1), self.origin_lat, self.origin_lon)
        i, j = np.nonzero(mask)
        corners = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j), (i, j)]  # SW SE NE NW SW: east = x, north = y
        return np.stack([ll[a, b] for a, b in corners], axis=1)


def density_grid(tracks: GroundTracks, poses: FramePoses, speeds: Speeds | None = None,
                 config: DensityConfig = DensityConfig()) -> DensityGrid:
    """Persons per m² per cell, normalised by how long the camera saw each cell, and mean flow.

    The extent is the union of the frames' footprints (``config.extent_m`` overrides it); points
    outside it are left out. Cells cut by the image border are biased by their unseen part, since
    a cell counts as seen when its centre is. ``speeds`` defaults to :func:`ground_speeds`.

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, *(np.zeros(2) for _ in range(2)),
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
    observed, k = _coverage(poses, fp, (e0, n0, cell, rows, cols), config.coverage_budget, f,
                              tracks.height_m)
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
    return FramePoses.from_arrays(poses.intr, poses.origin_lat, poses.origin_lon, poses.east_m[:f], poses.north_m[:f],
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
              f: int, height_m: float) -> tuple[np.ndarray, int]:
    """(cells,) frames each cell centre was in view (judged at ``height_m``, the points' plane: a
    head at a cell is seen where the cell's point at head height projects into the image), and the
    sampling step k.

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
    h = plane_homographies(_first(poses, f), height_m)
    observed = np.zeros(rows * cols)
    bounds = np.searchsorted(np.cumsum(pairs[sampled]), np.arange(CHUNK_PAIRS, int(pairs[sampled].sum()),
                                                                  CHUNK_PAIRS))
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
        seen = visible(poses, frame, centre, height_m, h)
        observed += np.bincount((r * cols + col)[seen], weights=lengths[chunk][row_of[pair_row]][seen],
                                minlength=rows * cols)
    return observed, k
