"""Detection-noise model: what an imperfect point detector would report on real trajectories.

No drone video can be had here, so the tracker is benchmarked on detections derived from the
real hand-annotated trajectories of DroneCrowd and UP-COUNT-TRACK. The model reproduces what makes crowd
tracking hard, each with a knob (``DetectionNoise``):

* **bursty misses**: every person is visible or hidden, switching by a two-state Markov chain, so a
  person in shadow stays missed for many frames (mean burst ``miss_burst`` frames);
* **hard people**: a fraction ``hard_fraction`` is missed far more often (``hard_miss_rate``),
  the rest at ``miss_rate``;
* **jitter**: Gaussian localisation noise, ``jitter_px`` per axis;
* **persistent false positives**: head-like points at fixed places of the scene, drawn over the
  whole area the flight saw, ``static_fp_ratio`` per person in view, each firing with
  ``static_fp_rate`` in a frame that sees it. They move with the camera: its motion is estimated
  from the annotated people themselves (``scene_motion``), since the annotations carry nothing
  else about it (``static_fp_follow_scene=False``: fixed in the image instead, ``static_fp_ratio``
  per person of the sequence, the model of earlier versions: the presets then had 0.3 and 0.1);
* **transient false positives**: Poisson(``transient_fp_ratio`` x people in the frame) per frame;
* **confidences**: Beta(``true_conf``) for people and Beta(``false_conf``) for false positives,
  overlapping, as a real detector's are.

Presets ``dronecrowd`` and ``upcount`` are calibrated against the paper's localiser: see the
replay benchmark in the README for the L-AP and baseline-tracker figures they give.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
    static_fp_follow_scene: bool = True

    def __post_init__(self) -> None:
        require(self, ("miss_rate", "hard_fraction", "hard_miss_rate", "static_fp_rate"), lambda v: 0.0 <= v < 1.0,
                "in [0, 1)")
        require(self, ("jitter_px", "static_fp_ratio", "transient_fp_ratio"), lambda v: v >= 0, ">= 0")
        require(self, ("miss_burst",), lambda v: v >= 1, ">= 1 frame")
        for name in ("true_conf", "false_conf"):
            if min(getattr(self, name)) <= 0:
                raise ConfigError(name, f"Beta parameters must be > 0, got {getattr(self, name)}")


NOISE_PRESETS = {
    "dronecrowd": DetectionNoise(miss_rate=0.3, jitter_px=1.2, static_fp_ratio=0.34, static_fp_rate=0.6),
    "upcount": DetectionNoise(miss_rate=0.15, hard_fraction=0.1, hard_miss_rate=0.6, jitter_px=3.0,
                              static_fp_ratio=0.35, transient_fp_ratio=0.06),
}
# The presets of earlier versions, whose persistent false positives were fixed in the image (to
# reproduce numbers measured with them).
NOISE_PRESETS["dronecrowd-image-fp"] = replace(NOISE_PRESETS["dronecrowd"], static_fp_ratio=0.3,
                                               static_fp_follow_scene=False)
NOISE_PRESETS["upcount-image-fp"] = replace(NOISE_PRESETS["upcount"], static_fp_ratio=0.1, static_fp_follow_scene=False)


def noise_preset(name: str) -> DetectionNoise:
    """A named noise model (``dronecrowd``, ``upcount``, or either with ``-image-fp``: the earlier model)."""
    if name not in NOISE_PRESETS:
        raise ConfigError("preset", f"unknown noise preset {name!r}; choose one of {', '.join(NOISE_PRESETS)}")
    return NOISE_PRESETS[name]


def _transform(maps: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Points ``xy`` (..., 2) through homogeneous 3 x 3 ``maps`` broadcast against them."""
    out = (maps[..., :2, :2] @ xy[..., None])[..., 0] + maps[..., :2, 2]
    return out / ((maps[..., 2:, :2] @ xy[..., None])[..., 0, 0] + maps[..., 2, 2])[..., None]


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


#: Consecutive sightings a frame needs for its scene-motion fit (fewer: the scene is taken as still).
_MIN_MOTION_PAIRS = 5


def scene_motion(gt: MotTable, num_frames: int) -> np.ndarray:
    """(num_frames + 1, 3, 3) maps from frame 1's image to each frame's, estimated from the people.

    Entry ``f`` maps a point of the scene as frame 1 saw it to where frame ``f`` sees it (entry 0 is
    unused). Each frame's step is the similarity (rotation, scale, shift) fitted by least squares
    to the annotated people seen in it and in the frame before, refitted once without the sightings
    beyond twice the first fit's RMS residual: people walking every way average out, and what is
    left is the camera's motion. A crowd walking one way biases it by part of their walk (a known
    limitation; the annotations carry nothing else about the camera).
    """
    order = np.lexsort((gt.frame, gt.id))
    frame, person, xy = gt.frame[order], gt.id[order], gt.xy[order]
    pair = (person[1:] == person[:-1]) & (frame[1:] == frame[:-1] + 1)
    at, a, b = frame[1:][pair], xy[:-1][pair], xy[1:][pair]
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]  # points as complex numbers
    keep = np.ones(len(at), dtype=bool)
    for _ in range(2):  # fit, then refit without the outliers of the first fit
        z, t, count = _similarity_per_frame(at, za, zb, keep, num_frames)
        residual = np.abs(z[at] * za + t[at] - zb)
        rms = np.sqrt(np.bincount(at, weights=residual**2 * keep, minlength=num_frames + 1) / np.maximum(count, 1))
        keep = residual <= 2.0 * rms[at] + 1e-9
    step = np.tile(np.eye(3), (num_frames + 1, 1, 1))
    fitted = count >= _MIN_MOTION_PAIRS
    step[fitted, 0, 0], step[fitted, 0, 1], step[fitted, 0, 2] = z[fitted].real, -z[fitted].imag, t[fitted].real
    step[fitted, 1, 0], step[fitted, 1, 1], step[fitted, 1, 2] = z[fitted].imag, z[fitted].real, t[fitted].imag
    maps = step.copy()
    for f in range(2, num_frames + 1):  # a loop over frames, not people: 3 x 3 products
        maps[f] = step[f] @ maps[f - 1]
    maps[1] = np.eye(3)
    return maps


def _similarity_per_frame(at: np.ndarray, za: np.ndarray, zb: np.ndarray, keep: np.ndarray, num_frames: int
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame, ``zb = z za + t`` for complex points (z: rotation and scale) over the kept pairs, and their count."""
    n = num_frames + 1
    w = keep.astype(float)
    count = np.bincount(at, weights=w, minlength=n)

    def mean(v: np.ndarray) -> np.ndarray:
        total = np.bincount(at, weights=v.real * w, minlength=n) + 1j * np.bincount(at, weights=v.imag * w, minlength=n)
        return total / np.maximum(count, 1)

    ma, mb = mean(za), mean(zb)
    da, db = za - ma[at], zb - mb[at]
    num = mean(np.conj(da) * db)
    den = np.bincount(at, weights=np.abs(da) ** 2 * w, minlength=n) / np.maximum(count, 1)
    z = np.where(den > 1e-9, num / np.where(den > 1e-9, den, 1.0), 1.0)
    return z, mb - z * ma, count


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
        if noise.static_fp_follow_scene:  # fixed in the scene: drawn where frame 1 saw the annotated area
            maps = scene_motion(gt, num_frames)
            back = _transform(np.linalg.inv(maps)[gt.frame], gt.xy)
            s_lo, s_hi = back.min(axis=0), back.max(axis=0)
            # static_fp_ratio per person in view, over the whole area the flight saw
            cover = float(np.prod(s_hi - s_lo)) / max(float(np.prod(hi - lo)), 1e-9)
            n_static = int(round(noise.static_fp_ratio * len(gt) / max(num_frames, 1) * max(cover, 1.0)))
            spot_at = _transform(maps[1:, None], rng.uniform(s_lo, s_hi, (n_static, 2)))
        else:  # fixed in the image, static_fp_ratio per person of the sequence
            n_static = int(round(noise.static_fp_ratio * len(ids)))
            spot_at = np.broadcast_to(rng.uniform(lo, hi, (n_static, 2)), (num_frames, n_static, 2))
        in_view = ((spot_at >= lo) & (spot_at <= hi)).all(axis=2)
        fire = (rng.random((num_frames, n_static)) < noise.static_fp_rate) & in_view
        f, s = np.nonzero(fire)
        frames.append(f + 1)
        xy.append(spot_at[f, s] + rng.normal(0.0, noise.jitter_px, (len(s), 2)))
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
