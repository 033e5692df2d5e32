"""Crowd analytics on the ground: head counts, walking speeds, and when ground was in view.

Everything works on whole arrays of a :class:`~crowdtrack.geo.georef.GroundTracks` at once: speeds
from one sort by (track, frame) and two ``searchsorted`` calls; what the camera saw from per-frame
plane homographies (shared by the density grid, :mod:`crowdtrack.geo.density`, and the counting
lines and zones, :mod:`crowdtrack.geo.lines`). Measured by ``python benchmarks/geo_speed.py``
(2,000 tracks over 10,000 frames, 1.9 M points; a nadir camera at 60 m drifting and turning; one
process on a 2-core AMD EPYC VM): ``count_people`` 0.05 s, ``ground_speeds`` 0.3 s,
``speed_histogram`` 0.05 s. With ``--tracks 5000`` (4.7 M points): 0.14 s, 0.94 s and 0.14 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import InputError, require
from crowdtrack.geo.georef import FramePoses, GroundTracks, rotations

#: (sampled frame, cell) pairs projected per chunk of a coverage pass: bounds its memory (~0.5 GB).
CHUNK_PAIRS = 4_000_000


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
    >>> p = FramePoses.from_arrays(k, 52.0, 17.0, *(np.array([v]) for v in (3.0, -2.0, 60.0, 30.0, -60.0, 1.0)),
    ...     fps=25.0)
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
    >>> p = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.zeros(1), np.zeros(1),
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


def observed_share(poses: FramePoses, samples: np.ndarray, num_frames: int, height_m: float = 0.0) -> np.ndarray:
    """(num_frames,) share of the ground points ``samples`` (S, 2) in view in each frame: how much of
    a counting line or zone the camera watched (a line outside the image counts nobody).

    >>> from crowdtrack.geo.camera import Intrinsics
    >>> p = FramePoses.from_arrays(Intrinsics.from_hfov(1920, 1080, 69.0), 52.0, 17.0, np.array([0.0, 500.0]),
    ...     np.zeros(2),
    ...                np.full(2, 60.0), np.zeros(2), np.full(2, -90.0), np.zeros(2), fps=25.0)
    >>> observed_share(p, np.array([[0.0, 0.0], [100.0, 0.0]]), 2).tolist()
    [0.5, 0.0]
    """
    h = plane_homographies(poses, height_m)
    s = len(samples)
    share = np.zeros(num_frames)
    step = max(1, CHUNK_PAIRS // max(s, 1))
    for start in range(0, num_frames, step):
        frames = np.arange(start, min(start + step, num_frames)) + 1
        seen = visible(poses, np.repeat(frames, s), np.tile(samples, (len(frames), 1)), height_m, h)
        share[frames - 1] = seen.reshape(len(frames), s).mean(axis=1)
    return share


@dataclass(frozen=True, slots=True, eq=False)
class PeopleCounts:
    """How many people the tracks show.

    Attributes:
        per_frame: (F,) points in each frame 1..F (the tracks as given: crowdtrack track writes confirmed
            tracks only).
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
