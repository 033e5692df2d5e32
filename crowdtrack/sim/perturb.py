"""Seeded perturbation of ground-truth trajectories into plausible tracker output.

Used to exercise the evaluation (``crowdtrack perturb``, the built-in sample, the benchmark and the
parity tests) where no tracker output exists yet. Each kind of tracker error has its own knob:

* ``jitter_px``: Gaussian position noise on every point (localisation error);
* ``miss_rate``: points dropped independently (missed detections);
* ``fragment_rate``: per point, the chance that the track breaks there and continues under a
  new id (fragmentation);
* ``swap_rate``: per point, the chance that the track exchanges its id with its nearest
  neighbour within ``swap_radius_px`` from that frame on (identity switch);
* ``false_track_ratio``: false tracks per ground-truth track, random walks of geometric length
  (mean ``false_track_length``) inside the ground truth's extent (persistent false positives);
* confidences: Beta(8, 2) for true points, Beta(2, 5) for false tracks, so that ranking by
  confidence is informative as it is for a real tracker.

This is not the detection-noise model of the tracker benchmark: it perturbs trajectories, not
detections, and makes no claim to reproduce a particular detector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import MAX_FRAMES, ConfigError, require
from crowdtrack.io.mot import MAX_ID
from crowdtrack.metrics.similarity import same_frame_pairs
from crowdtrack.types import MotTable

#: At most this many false tracks per ground-truth track (a tracker that bad is no test of anything).
MAX_FALSE_TRACK_RATIO = 100.0
#: At most this many rows of false tracks in one sequence (about 1 GB while they are made).
MAX_FALSE_ROWS = 20_000_000


@dataclass(frozen=True, slots=True)
class PerturbConfig:
    """Rates of each kind of tracker error (see the module docstring)."""

    jitter_px: float = 1.5
    miss_rate: float = 0.05
    fragment_rate: float = 0.002
    swap_rate: float = 0.001
    swap_radius_px: float = 15.0
    false_track_ratio: float = 0.1
    false_track_length: float = 40.0

    def __post_init__(self) -> None:
        require(self, ("miss_rate", "fragment_rate", "swap_rate"), lambda v: 0.0 <= v <= 1.0, "a probability in [0, 1]")
        require(self, ("jitter_px", "swap_radius_px"), lambda v: v >= 0, ">= 0")
        require(self, ("false_track_ratio",), lambda v: 0 <= v <= MAX_FALSE_TRACK_RATIO,
                f"in [0, {MAX_FALSE_TRACK_RATIO:g}] (false tracks per ground-truth track)")
        require(self, ("false_track_length",), lambda v: 1 <= v <= MAX_FRAMES, f"from 1 to {MAX_FRAMES:,} frames")


def perturb_tracks(gt: MotTable, num_frames: int, config: PerturbConfig, rng: np.random.Generator) -> MotTable:
    """Tracker-like predictions derived from ground truth.

    Args:
        gt: ground-truth rows; rows with confidence 0 are ignored.
        num_frames: sequence length (false tracks stay inside it).
        config: error rates.
        rng: the random generator (the only source of randomness).

    Returns:
        Predicted rows as 20 x 20 boxes, frame-sorted, ids 1..n.

    >>> gt = MotTable.from_points(np.arange(1, 11), np.ones(10, int), np.zeros((10, 2)), np.ones(10))
    >>> len(perturb_tracks(gt, 10, PerturbConfig(miss_rate=0, false_track_ratio=0), np.random.default_rng(0)))
    10
    """
    gt = gt.annotated()
    order = np.lexsort((gt.frame, gt.id))
    frame, ids, xy = gt.frame[order], gt.id[order].copy(), gt.xy[order]
    ids = _fragment(frame, ids, config.fragment_rate, rng)
    ids = _swap(frame, ids, xy, config, rng)
    xy = xy + rng.normal(0.0, config.jitter_px, size=xy.shape)
    keep = rng.random(len(frame)) >= config.miss_rate
    frame, ids, xy = frame[keep], ids[keep], xy[keep]
    conf = rng.beta(8.0, 2.0, size=len(frame))
    f_frame, f_ids, f_xy = _false_tracks(gt, num_frames, config, rng, first_id=int(ids.max(initial=0)) + 1)
    frame = np.concatenate([frame, f_frame])
    ids = np.concatenate([ids, f_ids])
    xy = np.concatenate([xy, f_xy])
    conf = np.concatenate([conf, rng.beta(2.0, 5.0, size=len(f_frame))])
    _, dense_ids = np.unique(ids, return_inverse=True)
    if len(dense_ids) and dense_ids.max() + 1 >= MAX_ID:
        raise ConfigError("false_track_ratio", "too many tracks for MOT ids")
    out = MotTable.from_points(frame, dense_ids + 1, xy, conf)
    return out.take(np.lexsort((out.id, out.frame)))


def _fragment(frame: np.ndarray, ids: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """New id after each break; rows sorted by (id, frame)."""
    same_track = np.zeros(len(ids), dtype=bool)
    same_track[1:] = ids[1:] == ids[:-1]
    breaks = (rng.random(len(ids)) < rate) | ~same_track
    return np.cumsum(breaks)


def _swap(frame: np.ndarray, ids: np.ndarray, xy: np.ndarray, config: PerturbConfig,
          rng: np.random.Generator) -> np.ndarray:
    """Exchange ids of a point and its nearest neighbour from the event's frame on."""
    events = np.flatnonzero(rng.random(len(ids)) < config.swap_rate)
    if len(events) == 0:
        return ids
    i, j = same_frame_pairs(frame[events], xy[events], frame, xy, radius=config.swap_radius_px)
    other = ids[j] != ids[events[i]]
    i, j = i[other], j[other]
    if len(i) == 0:
        return ids
    dist = np.linalg.norm(xy[events[i]] - xy[j], axis=1)
    best = np.lexsort((dist, i))
    first = np.concatenate([[True], i[best][1:] != i[best][:-1]])
    src, dst = events[i[best][first]], j[best][first]
    ids = ids.copy()
    for s, d in sorted(zip(src.tolist(), dst.tolist(), strict=True), key=lambda e: frame[e[0]]):
        f, a, b = frame[s], ids[s], ids[d]
        later = frame >= f
        to_b, to_a = later & (ids == a), later & (ids == b)
        ids[to_b], ids[to_a] = b, a
    return ids


def _false_tracks(gt: MotTable, num_frames: int, config: PerturbConfig, rng: np.random.Generator,
                  first_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_tracks = int(round(config.false_track_ratio * len(np.unique(gt.id))))
    if n_tracks == 0 or len(gt) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    expected = n_tracks * min(config.false_track_length, num_frames)
    if expected > MAX_FALSE_ROWS or first_id + n_tracks >= MAX_ID:
        raise ConfigError("false_track_ratio", f"{n_tracks:,} false tracks of about {expected / n_tracks:.0f} "
                                               f"frames each are more than this takes ({MAX_FALSE_ROWS:,} rows)")
    lengths = rng.geometric(1.0 / config.false_track_length, size=n_tracks)
    starts = rng.integers(1, num_frames + 1, size=n_tracks)
    lengths = np.minimum(lengths, num_frames - starts + 1)
    track = np.repeat(np.arange(n_tracks), lengths)
    offset = np.arange(len(track)) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    lo, hi = gt.xy.min(axis=0), gt.xy.max(axis=0)
    origin = rng.uniform(lo, hi, size=(n_tracks, 2))
    steps = rng.normal(0.0, 1.0, size=(len(track), 2))
    steps[offset == 0] = 0.0
    walk = np.cumsum(steps, axis=0)
    walk -= np.repeat(walk[np.cumsum(lengths) - lengths], lengths, axis=0)
    return starts[track] + offset, first_id + track, origin[track] + walk
