"""Crowding detector model: a detector that fails where people are many, or under something.

Structurally unlike ``detections.py``'s model, whose errors fall on every person alike: here they
follow the scene. Each knob of ``CrowdingModel``:

* **density**: each person's crowding ``c`` in [0, 1] is the number of other annotated people of
  the frame within ``density_radius_px`` (a KD-tree count) over ``crowd_neighbours``, capped at 1;
  people per area, ``neighbours / (pi r^2)``, in units a preset can pick from the data;
* **misses**: a two-state Markov chain per person (mean burst ``miss_burst`` frames) whose rate
  in each frame combines the person's own (``miss_rate``, or ``hard_miss_rate`` for a fraction
  ``hard_fraction``) with ``crowd_miss_rate x c``: recall falls as the crowd thickens;
* **occluders**: discs fixed in the scene (trees, canopies, awnings; they move with the camera
  as ``detections.py``'s false spots do), covering about ``occluder_cover`` of the area the flight
  saw, radii ``occluder_radius_px`` x U(0.5, 1.5). A fraction ``occluder_miss_rate`` of the people
  are hidden for as long as they are under one (the others show through gaps in it);
* **jitter**: Gaussian, ``jitter_px + crowd_jitter_px x c`` per axis: neighbours' heads pull a
  peak off its person;
* **false positives**: ghost heads beside people in crowds, Poisson(``ghost_ratio x c``) per
  person-frame at ``U(0.25, 1) x density_radius_px`` from them, and background ones,
  Poisson(``background_fp_ratio`` x people in the frame) per frame, uniform over the annotated
  area; none persistent;
* **miscalibrated confidences**: people Beta(``true_conf``) scaled by ``1 - crowd_conf_drop x c``
  (under-confident in crowds); false positives Beta(``false_conf``), but a fraction
  ``overconfident_fraction`` of them Beta(``overconfident_conf``), a high-confidence mode that no
  confidence threshold separates from the people.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdtrack.errors import require
from crowdtrack.sim._detector_parts import (
    SceneExtent,
    beta_mixture,
    check_beta,
    detections_table,
    hidden_states,
    neighbour_counts,
    polar_offsets,
    scene_extent,
    sorted_ground_truth,
    transient_false_positives,
)
from crowdtrack.types import MotTable

#: A chain's stationary miss rate is kept below 1 (a rate of 1 has no way out of the hidden state).
_MAX_ROW_MISS = 0.995


@dataclass(frozen=True, slots=True)
class CrowdingModel:
    """Knobs of the crowding detector model (see the module docstring); rates are per frame, lengths px."""

    miss_rate: float = 0.15
    hard_fraction: float = 0.1
    hard_miss_rate: float = 0.6
    miss_burst: float = 8.0
    density_radius_px: float = 30.0
    crowd_neighbours: float = 8.0
    crowd_miss_rate: float = 0.4
    jitter_px: float = 1.0
    crowd_jitter_px: float = 1.5
    occluder_cover: float = 0.05
    occluder_radius_px: float = 40.0
    occluder_miss_rate: float = 0.9
    ghost_ratio: float = 0.2
    background_fp_ratio: float = 0.1
    true_conf: tuple[float, float] = (5.0, 2.0)
    crowd_conf_drop: float = 0.4
    false_conf: tuple[float, float] = (2.0, 3.0)
    overconfident_fraction: float = 0.3
    overconfident_conf: tuple[float, float] = (9.0, 1.5)

    def __post_init__(self) -> None:
        require(self, ("miss_rate", "hard_fraction", "hard_miss_rate", "crowd_miss_rate", "occluder_cover"),
                lambda v: 0.0 <= v < 1.0, "in [0, 1)")
        require(self, ("occluder_miss_rate", "crowd_conf_drop", "overconfident_fraction"), lambda v: 0.0 <= v <= 1.0,
                "in [0, 1]")
        require(self, ("jitter_px", "crowd_jitter_px", "ghost_ratio", "background_fp_ratio"), lambda v: v >= 0,
                ">= 0")
        require(self, ("density_radius_px", "crowd_neighbours", "occluder_radius_px"), lambda v: v > 0, "> 0")
        require(self, ("miss_burst",), lambda v: v >= 1, ">= 1 frame")
        check_beta(self, ("true_conf", "false_conf", "overconfident_conf"))


#: Calibrated to the L-AP@10 of ``detections.py``'s presets on the same ground truth (DroneCrowd's
#: heads about 10 px apart at 100 m, UP-COUNT-TRACK's 4K frames about three times as far).
CROWDING_PRESETS = {
    "dronecrowd-crowding": CrowdingModel(),
    "upcount-crowding": CrowdingModel(miss_rate=0.03, hard_fraction=0.03, crowd_miss_rate=0.35,
                                      density_radius_px=100.0, jitter_px=3.0, crowd_jitter_px=2.0,
                                      occluder_radius_px=120.0, background_fp_ratio=0.05),
}


def crowding(gt_frame: np.ndarray, gt_xy: np.ndarray, model: CrowdingModel) -> np.ndarray:
    """(N,) each row's crowding in [0, 1]: its neighbours within ``density_radius_px`` over ``crowd_neighbours``.

    >>> crowding(np.array([1, 1, 1]), np.array([[0.0, 0], [10, 0], [99, 0]]),
    ...          CrowdingModel(density_radius_px=20.0, crowd_neighbours=2.0)).tolist()
    [0.5, 0.5, 0.0]
    """
    count = neighbour_counts(gt_frame, gt_xy, model.density_radius_px)
    return np.minimum(count / model.crowd_neighbours, 1.0)


def occluded(extent: SceneExtent, model: CrowdingModel, rng: np.random.Generator) -> np.ndarray:
    """(N,) bool: whether each row's point lies under one of the occluders drawn over the scene."""
    mean_area = np.pi * model.occluder_radius_px**2 * (1.0 + 1.0 / 12.0)  # E[r^2] for r = r0 U(0.5, 1.5)
    n = int(round(model.occluder_cover * extent.view_area * extent.views / mean_area))
    centre = rng.uniform(extent.scene_lo, extent.scene_hi, (n, 2))
    radius = model.occluder_radius_px * rng.uniform(0.5, 1.5, n)
    under = np.zeros(len(extent.scene_xy), dtype=bool)
    if n == 0 or len(under) == 0:
        return under
    near = cKDTree(extent.scene_xy).sparse_distance_matrix(cKDTree(centre), float(radius.max()),
                                                           output_type="ndarray")
    inside = near["v"] <= radius[near["j"]]
    under[near["i"][inside]] = True
    return under


def simulate_crowding(gt: MotTable, num_frames: int, model: CrowdingModel, rng: np.random.Generator) -> MotTable:
    """Detections (id 0, 20 x 20 boxes) of the crowding model for one sequence's ground truth.

    >>> gt = MotTable.from_points(np.arange(1, 101), np.ones(100, int), np.full((100, 2), 50.0), np.ones(100))
    >>> det = simulate_crowding(gt, 100, CrowdingModel(background_fp_ratio=0.0, occluder_cover=0.0),
    ...                         np.random.default_rng(0))
    >>> 50 < len(det) < 100, bool(np.all(det.id == 0))
    (True, True)
    """
    gt, person, n_people = sorted_ground_truth(gt)
    if len(gt) == 0:
        return MotTable.empty()
    c = crowding(gt.frame, gt.xy, model)
    hard = rng.random(n_people) < model.hard_fraction
    miss = np.where(hard, model.hard_miss_rate, model.miss_rate)
    row_miss = np.minimum(1.0 - (1.0 - miss[person]) * (1.0 - model.crowd_miss_rate * c), _MAX_ROW_MISS)
    hidden = hidden_states(person, gt.frame, miss, model.miss_burst, rng, row_miss=row_miss)
    extent = scene_extent(gt, num_frames)
    shows_through = rng.random(n_people) >= model.occluder_miss_rate
    seen = ~hidden & ~(occluded(extent, model, rng) & ~shows_through[person])
    n_seen = int(seen.sum())
    sigma = model.jitter_px + model.crowd_jitter_px * c[seen]
    frames = [gt.frame[seen]]
    xy = [gt.xy[seen] + rng.normal(0.0, 1.0, (n_seen, 2)) * sigma[:, None]]
    conf = [rng.beta(*model.true_conf, n_seen) * (1.0 - model.crowd_conf_drop * c[seen])]
    ghosts = rng.poisson(model.ghost_ratio * c)
    at = np.repeat(np.arange(len(gt)), ghosts)
    frames.append(gt.frame[at])
    xy.append(gt.xy[at] + polar_offsets(model.density_radius_px * rng.uniform(0.25, 1.0, len(at)), rng))
    per_frame = np.bincount(gt.frame, minlength=num_frames + 1)[1:num_frames + 1]
    f, points = transient_false_positives(per_frame, model.background_fp_ratio, extent.lo, extent.hi, rng)
    frames.append(f)
    xy.append(points)
    n_false = len(at) + len(f)
    conf.append(beta_mixture(n_false, model.false_conf, model.overconfident_conf, model.overconfident_fraction, rng))
    return detections_table(frames, xy, conf)
