"""Counting lines and zones drawn on the map: in/out crossings, occupancy, visitors and dwell time.

A moving drone makes lines in pixels meaningless, so lines and zones are drawn in WGS84 (a map, a
YAML or GeoJSON file: :mod:`crowdtrack.io.zones`) and evaluated on the tracks' ENU metres.

A line is the segment A->B; its **left side** (seen walking from A towards B) is **"in"**. The rules,
after what supervision's ``LineZone`` users ran into:

- only crossings of the drawn segment count, not of its infinite extension: the step between a
  track's two points must meet the segment itself;
- hysteresis: a side holds once a track has ``min_frames`` consecutive points on it, and a
  crossing is a change between held sides, so flicker across the line and back counts nothing
  and a track must stay ``min_frames`` points on the new side (a track's first held side is its
  starting side, never a crossing); a track may cross any number of times;
- the step into the new held side is the crossing; it counts only when its frames are at most
  ``max_gap`` apart (across a longer gap the path is unknown; the side still changes, uncounted);
- points exactly on the line count as on its left ("in") side;
- every line reports the fraction of the video's time it was in view: an unobserved line counts
  nobody, which is not the same as nobody crossing.

Zones are polygons (even-odd rule, :func:`points_in_polygon`); a track's dwell time is its points
inside / fps (gaps inside a zone are not filled).

Measured by ``python benchmarks/geo_speed.py`` (2,000 tracks over 10,000 frames, 1.9 M points; one
process on a 2-core AMD EPYC VM): ``count_lines`` 0.23 s for 4 lines, ``zone_stats`` 0.11 s for 3
zones (4.7 M points with ``--tracks 5000``: 0.74 s and 0.21 s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import ConfigError, require
from crowdtrack.geo.analytics import check_tracks, observed_share, track_order
from crowdtrack.geo.georef import FramePoses, GroundTracks, enu


def _check_positions(points: Sequence[tuple[float, float]]) -> None:
    for lat, lon in points:
        if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
            raise ConfigError("points", f"latitude {lat} outside [-90, 90]")
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            raise ConfigError("points", f"longitude {lon} outside [-180, 180]")


def _to_enu(points: Sequence[tuple[float, float]], origin_lat: float, origin_lon: float) -> np.ndarray:
    lat, lon = np.array(points, dtype=float).T
    return enu(lat, lon, origin_lat, origin_lon)


@dataclass(frozen=True, slots=True)
class CountingLine:
    """A named segment from ``a`` to ``b``, each ``(lat, lon)``; the left of A->B is "in".

    >>> CountingLine("gate", (52.0, 17.0), (52.0, 17.001)).enu(52.0, 17.0).round(2).tolist()
    [[0.0, 0.0], [68.68, 0.0]]
    """

    name: str
    a: tuple[float, float]
    b: tuple[float, float]

    def __post_init__(self) -> None:
        _check_positions([self.a, self.b])
        if tuple(self.a) == tuple(self.b):
            raise ConfigError("points", f"line {self.name!r} has both ends at {self.a}")

    def enu(self, origin_lat: float, origin_lon: float) -> np.ndarray:
        """(2, 2) A and B in local ENU metres around the origin."""
        return _to_enu([self.a, self.b], origin_lat, origin_lon)


@dataclass(frozen=True, slots=True)
class Zone:
    """A named polygon of ``(lat, lon)`` vertices (not repeating the first at the end).

    >>> Zone("stage", ((52.0, 17.0), (52.0, 17.001), (52.001, 17.0))).enu(52.0, 17.0).shape
    (3, 2)
    """

    name: str
    points: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if len(self.points) < 3:
            raise ConfigError("points", f"zone {self.name!r} needs at least 3 points, got {len(self.points)}")
        _check_positions(self.points)
        lat, lon = (v - v.mean() for v in np.asarray(self.points, dtype=float).T)  # centred: no cancellation
        crossing = crossing_edges(np.column_stack([lon, lat]))
        if crossing is not None:
            raise ConfigError("points", f"zone {self.name!r}: its edges {crossing[0] + 1} and {crossing[1] + 1} cross "
                                        "(a zone is one outline that does not cross itself: order its points "
                                        "around it)")
        if abs(np.sum(lon * np.roll(lat, -1) - np.roll(lon, -1) * lat)) < 1e-14:  # about 1 cm²
            raise ConfigError("points", f"zone {self.name!r} has no area (its points lie on one line)")

    def enu(self, origin_lat: float, origin_lon: float) -> np.ndarray:
        """(K, 2) vertices in local ENU metres around the origin."""
        return _to_enu(self.points, origin_lat, origin_lon)


def crossing_edges(ring: np.ndarray) -> tuple[int, int] | None:
    """The first pair of edges of the closed polygon ``ring`` (K, 2) that properly cross, or None.

    Edge ``k`` runs from vertex ``k`` to vertex ``k + 1`` (the last back to the first); edges that
    share a vertex are not compared. A crossing ring (a bow tie) is no outline: its signed area
    cancels between its lobes and which side is "inside" depends on the rule used, so counts in it
    would mean nothing. All pairs at once (K is a handful of vertices).

    >>> crossing_edges(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])) is None
    True
    >>> crossing_edges(np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
    (0, 2)
    """
    a, b = ring, np.roll(ring, -1, axis=0)

    def side(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Sign of the turn p -> q -> r, for every (edge of p q, point r) pair."""
        return np.sign((q[:, None, 0] - p[:, None, 0]) * (r[None, :, 1] - p[:, None, 1])
                       - (q[:, None, 1] - p[:, None, 1]) * (r[None, :, 0] - p[:, None, 0]))

    proper = (side(a, b, a) * side(a, b, b) < 0) & (side(a, b, a) * side(a, b, b) < 0).T
    k = len(ring)
    i, j = np.triu_indices(k, 2)
    apart = ~((i == 0) & (j == k - 1))  # the first and last edges share vertex 0
    hits = proper[i[apart], j[apart]]
    if not hits.any():
        return None
    first = int(np.argmax(hits))
    return int(i[apart][first]), int(j[apart][first])


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 2) inside ``polygon`` (K, 2), by the even-odd rule: a ray towards +x
    from a point crosses the boundary an odd number of times exactly when the point is inside.

    Vectorised over points (a loop over the K edges); points outside the polygon's bounding box are
    skipped first. Points on the boundary may go either way; NaN points are outside.

    >>> square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    >>> points_in_polygon(np.array([[1.0, 1.0], [3.0, 1.0], [1.0, -0.5], [np.nan, 1.0]]), square).tolist()
    [True, False, False, False]
    """
    x, y = points[:, 0], points[:, 1]
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    near = np.flatnonzero((x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]))
    px, py = x[near], y[near]
    odd = np.zeros(len(near), bool)
    for k in range(len(polygon)):
        (x0, y0), (x1, y1) = polygon[k - 1], polygon[k]
        if y0 == y1:
            continue  # a horizontal edge never straddles the ray
        straddles = (y0 > py) != (y1 > py)
        odd ^= straddles & (px < x0 + (py - y0) * (x1 - x0) / (y1 - y0))
    inside = np.zeros(len(points), bool)
    inside[near] = odd
    return inside


@dataclass(frozen=True, slots=True)
class LineConfig:
    """How crossings are counted.

    Attributes:
        min_frames: points a track must have on a side before that side holds (against flicker).
        max_gap: a crossing step may jump at most this many frames (the paper tracker's max_age).
        bin_s: width of the time bins of ``bin_in`` / ``bin_out``, s.
        samples: points along the segment whose share in view is its observed fraction.
    """

    min_frames: int = 3
    max_gap: int = 60
    bin_s: float = 10.0
    samples: int = 16

    def __post_init__(self) -> None:
        require(self, ("min_frames", "max_gap"), lambda v: v >= 1, ">= 1")
        require(self, ("samples",), lambda v: v >= 2, ">= 2 (both ends)")
        require(self, ("bin_s",), lambda v: v > 0, "> 0")


@dataclass(frozen=True, slots=True, eq=False)
class LineCount:
    """Crossings of one counting line.

    Attributes:
        name: the line's name.
        a_m, b_m: (2,) its ends in ENU metres; "in" is to the left of A->B (:attr:`in_direction`).
        in_total, out_total: crossings towards the left / right side.
        bin_s: bin width, s; bin b covers video time ``[b bin_s, (b + 1) bin_s)``.
        bin_in, bin_out: (B,) crossings per bin (at the time of the first point on the new side).
        bin_observed: (B,) mean share of the segment in view during each bin.
        observed_fraction: the same over the whole video (0: the line was never seen).
        event_track, event_frame: (E,) track id and frame of every crossing, in time order.
        event_in: (E,) True for "in".
    """

    name: str
    a_m: np.ndarray
    b_m: np.ndarray
    in_total: int
    out_total: int
    bin_s: float
    bin_in: np.ndarray
    bin_out: np.ndarray
    bin_observed: np.ndarray
    observed_fraction: float
    event_track: np.ndarray
    event_frame: np.ndarray
    event_in: np.ndarray

    @property
    def net(self) -> int:
        """``in_total - out_total``."""
        return self.in_total - self.out_total

    @property
    def in_direction(self) -> np.ndarray:
        """(2,) unit east/north vector pointing to the "in" side (for the report's arrow)."""
        d = self.b_m - self.a_m
        return np.array([-d[1], d[0]]) / np.hypot(*d)


@dataclass(frozen=True, slots=True, eq=False)
class _Sorted:
    """The points by (track, frame), finite positions only, shared by all lines."""

    track: np.ndarray
    frame: np.ndarray
    east: np.ndarray
    north: np.ndarray
    first: np.ndarray  # (P,) True at each track's first point


def _sorted_points(tracks: GroundTracks) -> _Sorted:
    order = track_order(tracks)
    order = order[np.isfinite(tracks.east_m[order]) & np.isfinite(tracks.north_m[order])]
    tid = tracks.track_id[order]
    first = np.r_[True, tid[1:] != tid[:-1]] if len(tid) else np.zeros(0, bool)
    return _Sorted(tid, np.asarray(tracks.frame, dtype=np.int64)[order], tracks.east_m[order],
                   tracks.north_m[order], first)


def _crossings(pts: _Sorted, a: np.ndarray, b: np.ndarray, config: LineConfig) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into ``pts``) of the first point after each counted crossing, and whether it went "in".

    Runs of constant side are found with one comparison of neighbours; runs of at least
    ``min_frames`` points are the held sides; a change between consecutive held runs of one track
    is a candidate, kept when its entering step is short enough and meets the segment.
    """
    d = b - a
    cross = d[0] * (pts.north - a[1]) - d[1] * (pts.east - a[0])  # > 0: left of A->B
    left = cross >= 0
    starts = np.flatnonzero(pts.first | np.r_[True, left[1:] != left[:-1]])
    lengths = np.diff(np.r_[starts, len(left)])
    held = starts[lengths >= config.min_frames]
    track_rank = np.cumsum(pts.first) - 1
    change = (track_rank[held[1:]] == track_rank[held[:-1]]) & (left[held[1:]] != left[held[:-1]])
    j = held[1:][change]
    i = j - 1  # the previous point of the same track: j is not a track's first point
    t = cross[i] / (cross[i] - cross[j])  # where the step meets the line (the sides differ, so no 0 / 0)
    qe = pts.east[i] + t * (pts.east[j] - pts.east[i])
    qn = pts.north[i] + t * (pts.north[j] - pts.north[i])
    u = ((qe - a[0]) * d[0] + (qn - a[1]) * d[1]) / (d @ d)  # position along A->B
    keep = (pts.frame[j] - pts.frame[i] <= config.max_gap) & (u >= 0.0) & (u <= 1.0)
    return j[keep], left[j[keep]]


def _bins(num_frames: int, fps: float, bin_s: float) -> tuple[int, np.ndarray]:
    """Number of bins and the (num_frames,) bin of each frame."""
    n = max(1, math.ceil(num_frames / fps / bin_s - 1e-9))
    return n, np.minimum(((np.arange(num_frames) / fps) // bin_s).astype(np.int64), n - 1)


def count_lines(tracks: GroundTracks, poses: FramePoses, lines: Sequence[CountingLine],
                config: LineConfig = LineConfig()) -> tuple[LineCount, ...]:
    """In/out/net crossings of each line, per time bin, with the share of time each was observed.

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> f = 8
    >>> p = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.zeros(f), np.zeros(f),
    ...                np.full(f, 60.0), np.zeros(f), np.full(f, -90.0), np.zeros(f), fps=1.0)
    >>> east = np.linspace(-3.5, 3.5, f)  # one person walking east across a north-going line
    >>> t = GroundTracks(np.arange(1, f + 1), np.ones(f, int), east, np.zeros(f), *(np.zeros(f) for _ in range(3)),
    ...                  1.0, f, 52.0, 17.0)
    >>> c, = count_lines(t, p, [CountingLine("gate", (51.9999, 17.0), (52.0001, 17.0))])
    >>> c.in_total, c.out_total, c.net, c.in_direction.round(3).tolist(), c.observed_fraction
    (0, 1, -1, [-1.0, 0.0], 1.0)
    """
    if config.bin_s * tracks.fps < 1:
        raise ConfigError("bin_s", f"a time bin must hold at least one frame (1 / {tracks.fps:g} s), "
                                   f"got {config.bin_s}")
    check_tracks(tracks, poses)
    pts = _sorted_points(tracks)
    f = tracks.num_frames
    n_bins, frame_bin = _bins(f, tracks.fps, config.bin_s)
    frames_per_bin = np.bincount(frame_bin, minlength=n_bins)
    out = []
    for line in lines:
        a, b = line.enu(tracks.origin_lat, tracks.origin_lon)
        idx, went_in = _crossings(pts, a, b, config)
        when = np.argsort(pts.frame[idx], kind="stable")
        idx, went_in = idx[when], went_in[when]
        ev_bin = frame_bin[pts.frame[idx] - 1]
        share = observed_share(poses, a + np.linspace(0.0, 1.0, config.samples)[:, None] * (b - a), f,
                               tracks.height_m)
        out.append(LineCount(
            line.name, a, b, int(went_in.sum()), int((~went_in).sum()), config.bin_s,
            np.bincount(ev_bin[went_in], minlength=n_bins), np.bincount(ev_bin[~went_in], minlength=n_bins),
            np.bincount(frame_bin, weights=share, minlength=n_bins) / frames_per_bin, float(share.mean()),
            pts.track[idx], pts.frame[idx], went_in))
    return tuple(out)


@dataclass(frozen=True, slots=True, eq=False)
class ZoneStats:
    """Who was inside one zone, and when.

    Attributes:
        name: the zone's name.
        polygon_m: (K, 2) its vertices in ENU metres.
        occupancy: (F,) points inside in each frame.
        visitor_ids: (V,) ids of the tracks with a point inside, ascending.
        dwell_s: (V,) each visitor's points inside / fps, s.
        observed_fraction: mean share of the zone in view over the video (from points sampled
            inside it).
    """

    name: str
    polygon_m: np.ndarray
    occupancy: np.ndarray
    visitor_ids: np.ndarray
    dwell_s: np.ndarray
    observed_fraction: float

    @property
    def unique_visitors(self) -> int:
        """Distinct tracks that entered."""
        return len(self.visitor_ids)

    @property
    def mean_dwell_s(self) -> float:
        """Mean dwell time of the visitors, s (NaN without visitors)."""
        return float(self.dwell_s.mean()) if len(self.dwell_s) else math.nan

    @property
    def area_m2(self) -> float:
        """The polygon's area (shoelace), m²."""
        return polygon_area_m2(self.polygon_m)

    @property
    def density(self) -> np.ndarray:
        """(F,) occupancy / area, persons/m² (crush risk from about 5)."""
        return self.occupancy / self.area_m2


def polygon_area_m2(polygon_m: np.ndarray) -> float:
    """The area of a polygon (K, 2) of ENU metres (shoelace), m².

    >>> polygon_area_m2(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0]]))
    6.0
    """
    x, y = polygon_m[:, 0], polygon_m[:, 1]
    return float(abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) / 2.0)


def zone_samples(polygon: np.ndarray, n: int = 64) -> np.ndarray:
    """Up to ``n`` (about evenly spread) points inside ``polygon`` (K, 2), for its observed share;
    a polygon too thin to hold a point of a 32 x 32 grid over its bounding box gives its vertices.

    >>> zone_samples(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]), 4).shape
    (4, 2)
    """
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    s = (np.arange(32) + 0.5) / 32
    gx, gy = np.meshgrid(lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1]))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    inside = grid[points_in_polygon(grid, polygon)]
    if len(inside) == 0:
        return polygon
    return inside[np.unique(np.linspace(0, len(inside) - 1, min(n, len(inside))).round().astype(np.int64))]


def zone_stats(tracks: GroundTracks, poses: FramePoses, zones: Sequence[Zone]) -> tuple[ZoneStats, ...]:
    """Occupancy per frame, unique visitors, dwell times and observed share of each zone.

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, *(np.zeros(3) for _ in range(2)),
    ...                np.full(3, 60.0), np.zeros(3), np.full(3, -90.0), np.zeros(3), fps=1.0)
    >>> t = GroundTracks(np.array([1, 2, 2, 3]), np.array([1, 1, 2, 2]), np.array([1.0, 1.0, 1.0, 50.0]),
    ...                  np.full(4, 1.0), *(np.zeros(4) for _ in range(3)), 1.0, 3, 52.0, 17.0)
    >>> z, = zone_stats(t, p, [Zone("box", ((52.0, 17.0), (52.0, 17.0001), (52.0001, 17.0001), (52.0001, 17.0)))])
    >>> z.occupancy.tolist(), z.unique_visitors, z.dwell_s.tolist(), z.mean_dwell_s, z.observed_fraction
    ([1, 2, 0], 2, [2.0, 1.0], 1.5, 1.0)
    """
    check_tracks(tracks, poses)
    en = np.column_stack([tracks.east_m, tracks.north_m])
    out = []
    for zone in zones:
        polygon = zone.enu(tracks.origin_lat, tracks.origin_lon)
        inside = points_in_polygon(en, polygon)
        occupancy = np.bincount(np.asarray(tracks.frame, dtype=np.int64)[inside] - 1, minlength=tracks.num_frames)
        ids, frames_in = np.unique(tracks.track_id[inside], return_counts=True)
        share = observed_share(poses, zone_samples(polygon), tracks.num_frames, tracks.height_m)
        out.append(ZoneStats(zone.name, polygon, occupancy, ids, frames_in / tracks.fps, float(share.mean())))
    return tuple(out)
