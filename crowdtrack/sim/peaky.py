"""Peaky detector model: what the peaks of a density-map localiser look like.

A localiser that predicts a density (or heat) map and takes its local maxima as people errs in
ways a box detector does not, and unlike ``detections.py``'s model. Each knob of ``PeakyModel``:

* **misses**: bursty, as in ``detections.py`` (a two-state Markov chain per person, mean burst
  ``miss_burst``; a fraction ``hard_fraction`` of people at ``hard_miss_rate``, the rest at
  ``miss_rate``);
* **correlated jitter**: each person's peak wanders from them by an AR(1) process per axis,
  ``e_t = jitter_corr e_(t-1) + sqrt(1 - jitter_corr^2) jitter_px n_t`` (stationary standard
  deviation ``jitter_px``; a gap of k frames in the annotations takes ``jitter_corr^k``): a blob's
  maximum drifts slowly, it does not flicker;
* **duplicate peaks**: a detected person shows a second peak in a fraction ``duplicate_rate`` of
  frames, in runs (a chain per person, mean run ``duplicate_burst`` frames), at an offset fixed
  per person, ``U(duplicate_min_px, duplicate_max_px)`` away in a random direction, with the
  person's confidence times ``duplicate_conf_scale``;
* **merged peaks**: people within ``merge_px`` of each other (chains of such pairs too) give one
  peak at the mean of their points, with the highest of their confidences;
* **bursts on textured ground**: regions fixed in the scene (moving with the camera as
  ``detections.py``'s false spots do), each a cluster of ``burst_spots`` spots within
  ``burst_radius_px`` of its centre, switching on for runs of ``burst_frames`` frames (on a
  fraction ``burst_rate`` of frames); while on, each spot in view fires with ``burst_fire_rate``.
  There are as many regions as give ``burst_fp_ratio`` such false positives per person in view
  and frame on average;
* **transient false positives**: Poisson(``transient_fp_ratio`` x people in the frame) per frame;
* **confidences**: Beta(``true_conf``) for people, Beta(``false_conf``) for false positives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from crowdtrack.errors import ConfigError, require
from crowdtrack.sim._detector_parts import (
    SceneExtent,
    check_beta,
    detections_table,
    hidden_states,
    polar_offsets,
    same_frame_pairs,
    scene_extent,
    sorted_ground_truth,
    transient_false_positives,
)
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True)
class PeakyModel:
    """Knobs of the peaky (density-map) detector model (see the module docstring); rates per frame, lengths px."""

    miss_rate: float = 0.25
    hard_fraction: float = 0.15
    hard_miss_rate: float = 0.7
    miss_burst: float = 8.0
    jitter_px: float = 1.5
    jitter_corr: float = 0.9
    duplicate_rate: float = 0.1
    duplicate_burst: float = 10.0
    duplicate_min_px: float = 3.0
    duplicate_max_px: float = 6.0
    duplicate_conf_scale: float = 0.7
    merge_px: float = 4.0
    burst_fp_ratio: float = 0.1
    burst_spots: int = 6
    burst_radius_px: float = 25.0
    burst_rate: float = 0.1
    burst_frames: float = 4.0
    burst_fire_rate: float = 0.8
    transient_fp_ratio: float = 0.05
    true_conf: tuple[float, float] = (5.0, 2.0)
    false_conf: tuple[float, float] = (2.0, 3.0)

    def __post_init__(self) -> None:
        require(self, ("miss_rate", "hard_fraction", "hard_miss_rate", "jitter_corr", "duplicate_rate", "burst_rate"),
                lambda v: 0.0 <= v < 1.0, "in [0, 1)")
        require(self, ("duplicate_conf_scale", "burst_fire_rate"), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        require(self, ("jitter_px", "duplicate_min_px", "merge_px", "burst_fp_ratio", "burst_radius_px",
                       "transient_fp_ratio"), lambda v: v >= 0, ">= 0")
        require(self, ("miss_burst", "duplicate_burst", "burst_frames"), lambda v: v >= 1, ">= 1 frame")
        require(self, ("burst_spots",), lambda v: v >= 1 and float(v).is_integer(), "a whole number >= 1")
        if self.duplicate_max_px < self.duplicate_min_px:
            raise ConfigError("duplicate_max_px", f"must be >= duplicate_min_px ({self.duplicate_min_px}), "
                                                  f"got {self.duplicate_max_px}")
        check_beta(self, ("true_conf", "false_conf"))


#: Calibrated to the L-AP@10 of ``detections.py``'s presets on the same ground truth, and so that
#: the ``paper`` tracker's HOTA on them is near its HOTA there (4K frames: UP-COUNT-TRACK's lengths
#: about three times DroneCrowd's; its moving drone slides new ground under each person every
#: frame, and the peaks' error forgets faster, jitter_corr 0.7).
PEAKY_PRESETS = {
    "dronecrowd-peaky": PeakyModel(miss_rate=0.3, burst_fp_ratio=0.2),
    "upcount-peaky": PeakyModel(miss_rate=0.15, hard_fraction=0.1, hard_miss_rate=0.6, jitter_px=3.0, jitter_corr=0.7,
                                duplicate_min_px=6.0, duplicate_max_px=15.0, merge_px=12.0, burst_radius_px=75.0),
}


def ar1_jitter(person: np.ndarray, frame: np.ndarray, n_people: int, sigma: float, corr: float,
               rng: np.random.Generator) -> np.ndarray:
    """(N, 2) AR(1) offsets per person (stationary standard deviation ``sigma`` per axis), rows sorted by frame.

    >>> e = ar1_jitter(np.zeros(3, int), np.array([1, 2, 3]), 1, 0.0, 0.5, np.random.default_rng(0))
    >>> e.tolist()
    [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    """
    state = rng.normal(0.0, sigma, (n_people, 2))  # stationary start
    last = np.full(n_people, -1, np.int64)
    out = np.zeros((len(person), 2))
    bounds = np.searchsorted(frame, np.arange(frame.min(), frame.max() + 2)) if len(frame) else np.zeros(1, int)
    for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        if lo == hi:
            continue
        p = person[lo:hi]
        keep = np.where(last[p] >= 0, corr ** (frame[lo] - last[p]).astype(float), 0.0)[:, None]
        fresh = np.sqrt(np.maximum(1.0 - keep**2, 0.0)) * rng.normal(0.0, sigma, (len(p), 2))
        state[p] = np.where(last[p, None] >= 0, keep * state[p] + fresh, state[p])
        last[p] = frame[lo]
        out[lo:hi] = state[p]
    return out


def merge_groups(frame: np.ndarray, xy: np.ndarray, merge_px: float) -> np.ndarray:
    """(N,) group label per row: rows of one frame chained by pairs within ``merge_px`` share one.

    >>> merge_groups(np.array([1, 1, 1, 2]), np.array([[0.0, 0], [3, 0], [20, 0], [1, 0]]), 4.0).tolist()
    [0, 0, 1, 2]
    """
    pairs = same_frame_pairs(frame, xy, merge_px)
    n = len(frame)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def texture_bursts(extent: SceneExtent, num_frames: int, people_per_frame: float, model: PeakyModel,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Frames and points of the false positives of textured regions (see the module docstring)."""
    per_region = model.burst_spots * model.burst_rate * model.burst_fire_rate
    n_regions = int(round(model.burst_fp_ratio * people_per_frame * extent.views / per_region))
    if n_regions == 0 or num_frames == 0:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    centre = rng.uniform(extent.scene_lo, extent.scene_hi, (n_regions, 2))
    spots_each = int(model.burst_spots)
    spread = model.burst_radius_px * np.sqrt(rng.random(n_regions * spots_each))  # uniform in the disc
    spots = np.repeat(centre, spots_each, axis=0) + polar_offsets(spread, rng)
    region_frame = np.repeat(np.arange(1, num_frames + 1), n_regions)
    region = np.tile(np.arange(n_regions), num_frames)
    # the chain's "hidden" state is a region's burst: on a fraction burst_rate of frames, burst_frames long
    on = hidden_states(region, region_frame, np.full(n_regions, model.burst_rate), model.burst_frames, rng)
    on = on.reshape(num_frames, n_regions)
    spot_at = extent.to_image(spots)
    fire = np.repeat(on, spots_each, axis=1) & extent.in_view(spot_at)
    fire &= rng.random(fire.shape) < model.burst_fire_rate
    f, s = np.nonzero(fire)
    return f + 1, spot_at[f, s] + rng.normal(0.0, model.jitter_px, (len(s), 2))


def simulate_peaky(gt: MotTable, num_frames: int, model: PeakyModel, rng: np.random.Generator) -> MotTable:
    """Detections (id 0, 20 x 20 boxes) of the peaky model for one sequence's ground truth.

    >>> gt = MotTable.from_points(np.arange(1, 101), np.ones(100, int), np.full((100, 2), 50.0), np.ones(100))
    >>> det = simulate_peaky(gt, 100, PeakyModel(burst_fp_ratio=0.0, transient_fp_ratio=0.0),
    ...                      np.random.default_rng(0))
    >>> 40 < len(det) < 130, bool(np.all(det.id == 0))
    (True, True)
    """
    gt, person, n_people = sorted_ground_truth(gt)
    if len(gt) == 0:
        return MotTable.empty()
    hard = rng.random(n_people) < model.hard_fraction
    miss = np.where(hard, model.hard_miss_rate, model.miss_rate)
    seen = np.flatnonzero(~hidden_states(person, gt.frame, miss, model.miss_burst, rng))
    peak = gt.xy + ar1_jitter(person, gt.frame, n_people, model.jitter_px, model.jitter_corr, rng)
    true_conf = rng.beta(*model.true_conf, len(gt))
    group = merge_groups(gt.frame[seen], gt.xy[seen], model.merge_px)
    size = np.bincount(group)
    first = np.unique(group, return_index=True)[1]  # one row per group, in frame order
    frames = [gt.frame[seen][first]]
    xy = [np.column_stack([np.bincount(group, weights=peak[seen, k]) for k in (0, 1)])[group[first]]
          / size[group[first], None]]
    top = np.full(len(size), -np.inf)
    np.maximum.at(top, group, true_conf[seen])
    conf = [top[group[first]]]
    # a second peak: a chain per person ("hidden" = doubled), shown for people detected alone
    doubled = hidden_states(person, gt.frame, np.full(n_people, model.duplicate_rate), model.duplicate_burst, rng)
    offset = polar_offsets(rng.uniform(model.duplicate_min_px, model.duplicate_max_px, n_people), rng)
    twin = seen[doubled[seen] & (size[group] == 1)]
    frames.append(gt.frame[twin])
    xy.append(peak[twin] + offset[person[twin]])
    conf.append(true_conf[twin] * model.duplicate_conf_scale)
    extent = scene_extent(gt, num_frames)
    f, points = texture_bursts(extent, num_frames, len(gt) / max(num_frames, 1), model, rng)
    frames.append(f)
    xy.append(points)
    per_frame = np.bincount(gt.frame, minlength=num_frames + 1)[1:num_frames + 1]
    f, points = transient_false_positives(per_frame, model.transient_fp_ratio, extent.lo, extent.hi, rng)
    frames.append(f)
    xy.append(points)
    conf.append(rng.beta(*model.false_conf, sum(len(x) for x in xy[2:])))
    return detections_table(frames, xy, conf)
