"""Pieces the detector models share: the scene as the flight saw it, and bursty two-state chains.

Every model of ``detections.py``, ``crowding.py`` and ``peaky.py`` needs things fixed in the
scene (false spots, occluders, textured ground) that move with the camera, whose motion the
annotations carry only through the people themselves (``scene_motion``), and states that persist
over runs of frames (a person in shadow, a region of ground that fires) rather than flicker
(``hidden_states``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdtrack.errors import ConfigError
from crowdtrack.types import MotTable


def transform(maps: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Points ``xy`` (..., 2) through homogeneous 3 x 3 ``maps`` broadcast against them.

    >>> transform(np.diag([2.0, 2.0, 1.0]), np.array([1.0, 3.0])).tolist()
    [2.0, 6.0]
    """
    out = (maps[..., :2, :2] @ xy[..., None])[..., 0] + maps[..., :2, 2]
    return out / ((maps[..., 2:, :2] @ xy[..., None])[..., 0, 0] + maps[..., 2, 2])[..., None]


def hidden_states(person: np.ndarray, frame: np.ndarray, miss: np.ndarray, burst: float, rng: np.random.Generator,
                  row_miss: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: whether each row's person is hidden in that frame (a two-state Markov chain per person).

    Rows must be sorted by frame. A person leaves the hidden state with probability 1 / burst and
    enters it with ``p_in = miss * p_out / (1 - miss)``, so the stationary miss rate is ``miss``
    (per person, ``miss (P,)``), or, with ``row_miss (N,)``, follows each row's own rate (a person
    walking into a crowd): the chain starts from ``miss`` and moves with the row's rate.

    >>> hidden_states(np.zeros(4, int), np.arange(1, 5), np.array([0.0]), 4.0, np.random.default_rng(0)).tolist()
    [False, False, False, False]
    """
    p_out = 1.0 / burst
    rate = miss[person] if row_miss is None else row_miss
    p_in = np.minimum(1.0, rate * p_out / (1.0 - rate))
    hidden = np.zeros(len(person), dtype=bool)
    state = rng.random(len(miss)) < miss  # start in the stationary distribution
    bounds = np.searchsorted(frame, np.arange(frame.min(), frame.max() + 2)) if len(frame) else np.zeros(1, int)
    for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        p = person[lo:hi]
        u = rng.random(len(p))
        s = state[p]
        state[p] = np.where(s, u >= p_out, u < p_in[lo:hi])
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


#: The most views' worth of scene a sequence is taken to have seen (UP-COUNT-TRACK's flights: up to 12).
MAX_SCENE_VIEWS = 50.0


@dataclass(frozen=True, slots=True, eq=False)
class SceneExtent:
    """Where a sequence's annotated people were, in the image and in the scene.

    Attributes:
        maps: (num_frames + 1, 3, 3) frame 1's image to each frame's (``scene_motion``).
        lo, hi: (2,) corners of the box holding every annotated point, image px: "in view".
        scene_xy: (N,) the rows' points carried back to frame 1's image (the scene's coordinates).
        scene_lo, scene_hi: (2,) corners of the box holding ``scene_xy``: the area the flight saw.
    """

    maps: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scene_xy: np.ndarray
    scene_lo: np.ndarray
    scene_hi: np.ndarray

    @property
    def cover(self) -> float:
        """How many views' worth of scene the flight saw (at least 1 for a still camera)."""
        return max(float(np.prod(self.scene_hi - self.scene_lo)) / max(float(np.prod(self.hi - self.lo)), 1e-9), 1.0)

    @property
    def views(self) -> float:
        """``cover``, but at most ``MAX_SCENE_VIEWS``: what the count of things in the scene scales with.

        A sequence whose people jump about (not a flight: a test's random points, an annotation
        error) makes the similarity fits degenerate and the scene's box absurdly large.
        """
        return min(self.cover, MAX_SCENE_VIEWS)

    @property
    def view_area(self) -> float:
        """Area of the annotated box of the image, px^2."""
        return float(np.prod(self.hi - self.lo))

    def to_image(self, scene_xy: np.ndarray) -> np.ndarray:
        """(num_frames, K, 2): scene points ``(K, 2)`` where frames 1 .. num_frames see them."""
        return transform(self.maps[1:, None], scene_xy)

    def in_view(self, image_xy: np.ndarray) -> np.ndarray:
        """Bool mask over ``image_xy (..., 2)``: inside the annotated area of the image."""
        return np.asarray(((image_xy >= self.lo) & (image_xy <= self.hi)).all(axis=-1))


def scene_extent(gt: MotTable, num_frames: int) -> SceneExtent:
    """The ``SceneExtent`` of a sequence's (annotated, non-empty) ground truth."""
    maps = scene_motion(gt, num_frames)
    back = transform(np.linalg.inv(maps)[gt.frame], gt.xy)
    return SceneExtent(maps, gt.xy.min(axis=0), gt.xy.max(axis=0), back, back.min(axis=0), back.max(axis=0))


def same_frame_pairs(frame: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
    """(M, 2) int: the row pairs ``i < j`` of one frame whose points are at most ``radius`` px apart.

    One KD-tree over ``(x, y, frame * 3 radius)``: rows of different frames are further apart than
    ``radius`` whatever their points, so one query serves every frame at once.

    >>> same_frame_pairs(np.array([1, 1, 2]), np.array([[0.0, 0.0], [3.0, 4.0], [0.0, 0.0]]), 5.0).tolist()
    [[0, 1]]
    """
    if len(frame) < 2 or radius <= 0:
        return np.zeros((0, 2), np.int64)
    tree = cKDTree(_stacked(frame, xy, radius))
    return np.asarray(tree.query_pairs(radius, output_type="ndarray"), np.int64).reshape(-1, 2)


def neighbour_counts(frame: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
    """(N,) int: how many other rows of its frame lie within ``radius`` px of each row (local density).

    >>> neighbour_counts(np.array([1, 1, 1, 2]), np.array([[0.0, 0], [3, 0], [9, 0], [1, 0]]), 5.0).tolist()
    [1, 1, 0, 0]
    """
    if len(frame) == 0:
        return np.zeros(0, np.int64)
    points = _stacked(frame, xy, radius)
    return np.asarray(cKDTree(points).query_ball_point(points, radius, return_length=True), np.int64) - 1


def _stacked(frame: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
    """(N, 3) points ``x, y, frame * 3 radius`` relative to the first row (rows of other frames out of reach)."""
    return np.column_stack([xy, (frame - frame.min()) * (3.0 * max(radius, 1.0))])


def polar_offsets(distance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 2) offsets of the given lengths, px, in uniformly random directions."""
    angle = rng.uniform(0.0, 2.0 * np.pi, len(distance))
    return np.column_stack([np.cos(angle), np.sin(angle)]) * distance[:, None]


def beta_mixture(n: int, main: tuple[float, float], other: tuple[float, float], other_fraction: float,
                 rng: np.random.Generator) -> np.ndarray:
    """(n,) confidences: each from Beta(``other``) with probability ``other_fraction``, else Beta(``main``)."""
    pick = rng.random(n) < other_fraction
    return np.where(pick, rng.beta(*other, n), rng.beta(*main, n))


def check_beta(config: object, names: tuple[str, ...]) -> None:
    """Refuse Beta parameter pairs of a configuration that are not both > 0."""
    for name in names:
        value = getattr(config, name)
        if len(value) != 2 or min(value) <= 0:
            raise ConfigError(name, f"Beta parameters must be two numbers > 0, got {value}")


def sorted_ground_truth(gt: MotTable) -> tuple[MotTable, np.ndarray, int]:
    """The annotated rows in frame order, each row's person index, and the number of people."""
    gt = gt.annotated()
    gt = gt.take(np.argsort(gt.frame, kind="stable"))
    ids, person = np.unique(gt.id, return_inverse=True)
    return gt, person.reshape(-1), len(ids)


def detections_table(frames: list[np.ndarray], xy: list[np.ndarray], conf: list[np.ndarray]) -> MotTable:
    """Detections (id 0, 20 x 20 boxes) from parts, in frame order (stable: each part's rows keep their order)."""
    frame = np.concatenate(frames).astype(np.int64)
    order = np.argsort(frame, kind="stable")
    points = np.concatenate(xy).reshape(-1, 2)[order]
    return MotTable.from_points(frame[order], np.zeros(len(frame), np.int64), points, np.concatenate(conf)[order])


def transient_false_positives(per_frame: np.ndarray, ratio: float, extent_lo: np.ndarray, extent_hi: np.ndarray,
                              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Frames and points of Poisson(``ratio`` x people in the frame) false positives per frame, uniform in the box."""
    count = rng.poisson(ratio * per_frame)
    f = np.repeat(np.arange(1, len(per_frame) + 1), count)
    return f, rng.uniform(extent_lo, extent_hi, (len(f), 2))
