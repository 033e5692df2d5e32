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

Two structurally different detector models share this module's entry points, so that a tracker
setting can be checked on more than one detector: ``crowding.py`` (recall, localisation and
confidence that degrade with local density, occluders fixed in the scene, over-confident false
positives) and ``peaky.py`` (a density-map localiser's peaks: duplicates, merges, bursts of false
peaks on textured ground, jitter correlated in time). ``noise_preset`` knows all their presets
(``<dataset>-crowding``, ``<dataset>-peaky``, calibrated to the same L-AP@10) and
``simulate_detections`` runs whichever model it is given. The pieces they share (the scene's
motion, the bursty chains) are in ``_detector_parts.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from crowdtrack.errors import ConfigError, require
from crowdtrack.sim._detector_parts import hidden_states, scene_extent, scene_motion
from crowdtrack.sim.crowding import CROWDING_PRESETS, CrowdingModel, simulate_crowding
from crowdtrack.sim.peaky import PEAKY_PRESETS, PeakyModel, simulate_peaky
from crowdtrack.types import MotTable

__all__ = ["NOISE_PRESETS", "DetectionNoise", "DetectorModel", "noise_preset", "scene_motion", "simulate_detections"]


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

#: The detector models: this module's, and the structurally different ones of ``crowding.py`` and ``peaky.py``.
DetectorModel = DetectionNoise | CrowdingModel | PeakyModel

#: Every named detector model (``crowdtrack detsim --preset``): this model's presets, then the others'.
DETECTOR_PRESETS: dict[str, DetectorModel] = {**NOISE_PRESETS, **CROWDING_PRESETS, **PEAKY_PRESETS}


def noise_preset(name: str) -> DetectorModel:
    """A named detector model.

    ``dronecrowd`` and ``upcount`` (or either with ``-image-fp``: the earlier version) are this
    module's model; ``<dataset>-crowding`` and ``<dataset>-peaky`` the models of ``crowding.py``
    and ``peaky.py``, calibrated to the same L-AP@10 on that dataset.

    >>> type(noise_preset("upcount-peaky")).__name__
    'PeakyModel'
    """
    if name not in DETECTOR_PRESETS:
        raise ConfigError("preset", f"unknown noise preset {name!r}; choose one of {', '.join(DETECTOR_PRESETS)}")
    return DETECTOR_PRESETS[name]


def simulate_detections(gt: MotTable, num_frames: int, noise: DetectorModel, rng: np.random.Generator) -> MotTable:
    """Detections (id 0, 20 x 20 boxes) for one sequence's ground truth, by whichever model ``noise`` configures.

    >>> gt = MotTable.from_points(np.arange(1, 101), np.ones(100, int), np.full((100, 2), 50.0), np.ones(100))
    >>> det = simulate_detections(gt, 100, DetectionNoise(static_fp_ratio=0, transient_fp_ratio=0),
    ...                           np.random.default_rng(0))
    >>> 40 < len(det) < 100, bool(np.all(det.id == 0))
    (True, True)
    """
    if isinstance(noise, CrowdingModel):
        return simulate_crowding(gt, num_frames, noise, rng)
    if isinstance(noise, PeakyModel):
        return simulate_peaky(gt, num_frames, noise, rng)
    gt = gt.annotated()
    order = np.argsort(gt.frame, kind="stable")
    gt = gt.take(order)
    ids, person = np.unique(gt.id, return_inverse=True)
    hard = rng.random(len(ids)) < noise.hard_fraction
    miss = np.where(hard, noise.hard_miss_rate, noise.miss_rate)
    seen = ~hidden_states(person, gt.frame, miss, noise.miss_burst, rng)
    frames = [gt.frame[seen]]
    xy = [gt.xy[seen] + rng.normal(0.0, noise.jitter_px, (int(seen.sum()), 2))]
    conf = [rng.beta(*noise.true_conf, int(seen.sum()))]
    if len(gt):
        lo, hi = gt.xy.min(axis=0), gt.xy.max(axis=0)
        if noise.static_fp_follow_scene:  # fixed in the scene: drawn where frame 1 saw the annotated area
            extent = scene_extent(gt, num_frames)
            # static_fp_ratio per person in view, over the whole area the flight saw
            n_static = int(round(noise.static_fp_ratio * len(gt) / max(num_frames, 1) * extent.cover))
            spot_at = extent.to_image(rng.uniform(extent.scene_lo, extent.scene_hi, (n_static, 2)))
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
