"""Detection-noise model: what an imperfect point detector would report on real trajectories.

No drone video can be had here, so the tracker is benchmarked on detections derived from the
real hand-annotated trajectories of ``../shared/data``. The model reproduces what makes crowd
tracking hard, each with a knob (``DetectionNoise``):

* **bursty misses**: every person is visible or hidden, switching by a two-state Markov chain, so a
  person in shadow stays missed for many frames (mean burst ``miss_burst`` frames);
* **hard people**: a fraction ``hard_fraction`` is missed far more often (``hard_miss_rate``),
  the rest at ``miss_rate``;
* **jitter**: Gaussian localisation noise, ``jitter_px`` per axis;
* **persistent false positives**: ``static_fp_ratio`` head-like scene points per person, at fixed
  places drawn over the annotated area, each firing in a frame with ``static_fp_rate``. The
  points stay fixed in the image: the annotations carry no camera motion to move them with (for
  the moving UP-COUNT drone this makes them easier to reject than real clutter, a known
  limitation);
* **transient false positives**: Poisson(``transient_fp_ratio`` x people in the frame) per frame;
* **confidences**: Beta(``true_conf``) for people and Beta(``false_conf``) for false positives,
  overlapping, as a real detector's are.

Presets ``dronecrowd`` and ``upcount`` are calibrated against the paper's localiser: see the
replay benchmark in the README for the L-AP and baseline-tracker figures they give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import ConfigError, require
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True)
class DetectionNoise:
    """Knobs of the detection-noise model (see the module docstring); rates are per frame."""

    miss_rate: float = 0.25
    hard_fraction: float = 0.15
    hard_miss_rate: float = 0.7
    miss_burst: float = 8.0
    jitter_px: float = 2.0
    static_fp_ratio: float = 0.15
    static_fp_rate: float = 0.5
    transient_fp_ratio: float = 0.1
    true_conf: tuple[float, float] = (5.0, 2.0)
    false_conf: tuple[float, float] = (2.0, 3.0)

    def __post_init__(self) -> None:
        require(self, ("miss_rate", "hard_fraction", "hard_miss_rate", "static_fp_rate"), lambda v: 0.0 <= v < 1.0,
                "in [0, 1)")
        require(self, ("jitter_px", "static_fp_ratio", "transient_fp_ratio"), lambda v: v >= 0, ">= 0")
        require(self, ("miss_burst",), lambda v: v >= 1, ">= 1 frame")
        for name in ("true_conf", "false_conf"):
            if min(getattr(self, name)) <= 0:
                raise ConfigError(name, f"Beta parameters must be > 0, got {getattr(self, name)}")


NOISE_PRESETS = {
    "dronecrowd": DetectionNoise(miss_rate=0.3, jitter_px=1.2, static_fp_ratio=0.3, static_fp_rate=0.6),
    "upcount": DetectionNoise(miss_rate=0.15, hard_fraction=0.1, hard_miss_rate=0.6, jitter_px=3.0,
                              static_fp_ratio=0.1, transient_fp_ratio=0.06),
}


def noise_preset(name: str) -> DetectionNoise:
    """A named noise model (``dronecrowd`` or ``upcount``)."""
    if name not in NOISE_PRESETS:
        raise ConfigError("preset", f"unknown noise preset {name!r}; choose one of {', '.join(NOISE_PRESETS)}")
    return NOISE_PRESETS[name]


def _hidden_states(person: np.ndarray, frame: np.ndarray, miss: np.ndarray, burst: float,
                   rng: np.random.Generator) -> np.ndarray:
    """(N,) bool: whether each row's person is hidden in that frame (a two-state Markov chain per person).

    Rows must be sorted by frame. A person leaves the hidden state with probability 1 / burst and
    enters it with ``p_in = miss * p_out / (1 - miss)``, so the stationary miss rate is ``miss``.
    """
    p_out = 1.0 / burst
    p_in = np.minimum(1.0, miss * p_out / (1.0 - miss))
    hidden = np.zeros(len(person), dtype=bool)
    state = rng.random(len(miss)) < miss  # start in the stationary distribution
    bounds = np.searchsorted(frame, np.arange(frame.min(), frame.max() + 2)) if len(frame) else np.zeros(1, int)
    for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        p = person[lo:hi]
        u = rng.random(len(p))
        s = state[p]
        state[p] = np.where(s, u >= p_out, u < p_in[p])
        hidden[lo:hi] = state[p]
    return hidden


def simulate_detections(gt: MotTable, num_frames: int, noise: DetectionNoise, rng: np.random.Generator) -> MotTable:
    """Detections (id 0, 20 x 20 boxes) for one sequence's ground truth.

    >>> gt = MotTable.from_points(np.arange(1, 101), np.ones(100, int), np.full((100, 2), 50.0), np.ones(100))
    >>> det = simulate_detections(gt, 100, DetectionNoise(static_fp_ratio=0, transient_fp_ratio=0),
    ...                           np.random.default_rng(0))
    >>> 40 < len(det) < 100, bool(np.all(det.id == 0))
    (True, True)
    """
    gt = gt.annotated()
    order = np.argsort(gt.frame, kind="stable")
    gt = gt.take(order)
    ids, person = np.unique(gt.id, return_inverse=True)
    hard = rng.random(len(ids)) < noise.hard_fraction
    miss = np.where(hard, noise.hard_miss_rate, noise.miss_rate)
    seen = ~_hidden_states(person, gt.frame, miss, noise.miss_burst, rng)
    frames = [gt.frame[seen]]
    xy = [gt.xy[seen] + rng.normal(0.0, noise.jitter_px, (int(seen.sum()), 2))]
    conf = [rng.beta(*noise.true_conf, int(seen.sum()))]
    if len(gt):
        lo, hi = gt.xy.min(axis=0), gt.xy.max(axis=0)
        n_static = int(round(noise.static_fp_ratio * len(ids)))
        spots = rng.uniform(lo, hi, (n_static, 2))
        fire = rng.random((num_frames, n_static)) < noise.static_fp_rate
        f, s = np.nonzero(fire)
        frames.append(f + 1)
        xy.append(spots[s] + rng.normal(0.0, noise.jitter_px, (len(s), 2)))
        conf.append(rng.beta(*noise.false_conf, len(s)))
        per_frame = np.bincount(gt.frame, minlength=num_frames + 1)[1:]
        n_transient = rng.poisson(noise.transient_fp_ratio * per_frame)
        f = np.repeat(np.arange(1, num_frames + 1), n_transient)
        frames.append(f)
        xy.append(rng.uniform(lo, hi, (len(f), 2)))
        conf.append(rng.beta(*noise.false_conf, len(f)))
    frame = np.concatenate(frames)
    order = np.argsort(frame, kind="stable")
    points = np.concatenate(xy)[order]
    return MotTable.from_points(frame[order], np.zeros(len(frame), np.int64), points, np.concatenate(conf)[order])
