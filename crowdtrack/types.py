"""Core data types: frozen batches of parallel arrays, validated once at the boundary."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import dense_keys, select

#: The box side the datasets and the paper's code use for a point annotation (px).
POINT_BOX_SIZE = 20.0


def _check(name: str, arr: np.ndarray, shape: tuple[int | None, ...], dtype: type) -> None:
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.issubdtype(arr.dtype, dtype):
        raise ValueError(f"{name}: expected dtype {np.dtype(dtype).name}, got {arr.dtype}")


@dataclass(frozen=True, slots=True, eq=False)
class MotTable:
    """Rows of a MOT file (ground truth, predictions or detections) as parallel arrays.

    Attributes:
        frame: (N,) int64, 1-based frame index.
        id: (N,) int64, track id (0 for detections that have none).
        box: (N, 4) float64, ``x_left, y_top, w, h`` in px, exactly as read.
        conf: (N,) float64, confidence (ground truth: 0 marks a row to ignore).
    """

    frame: np.ndarray
    id: np.ndarray
    box: np.ndarray
    conf: np.ndarray

    def __post_init__(self) -> None:
        _check("frame", self.frame, (None,), np.integer)
        n = len(self.frame)
        _check("id", self.id, (n,), np.integer)
        _check("box", self.box, (n, 4), np.floating)
        _check("conf", self.conf, (n,), np.floating)
        if not (np.isfinite(self.box).all() and np.isfinite(self.conf).all()):
            raise ValueError("box/conf: NaN or infinite values")

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def empty(cls) -> MotTable:
        """A table with no rows."""
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0))

    @classmethod
    def from_points(cls, frame: np.ndarray, ids: np.ndarray, xy: np.ndarray, conf: np.ndarray,
                    box_size: float = POINT_BOX_SIZE) -> MotTable:
        """Rows for points ``xy (N, 2)``, each stored as a ``box_size`` square centred on it."""
        half = box_size / 2.0
        n = len(xy)
        box = np.column_stack([xy[:, 0] - half, xy[:, 1] - half, np.full(n, box_size), np.full(n, box_size)])
        return cls(np.asarray(frame, np.int64), np.asarray(ids, np.int64), box, np.asarray(conf, np.float64))

    @property
    def xy(self) -> np.ndarray:
        """(N, 2) box centres in px: the person's point."""
        return self.box[:, :2] + self.box[:, 2:] / 2.0

    def take(self, index: np.ndarray) -> MotTable:
        """A new table of the rows selected by an index or boolean mask."""
        return MotTable(select(self.frame, index), select(self.id, index), select(self.box, index),
                        select(self.conf, index))

    def annotated(self) -> MotTable:
        """The ground-truth rows that count: ``int(conf) != 0`` (MOTChallenge's zero-marked rule).

        # ref: trackeval/datasets/mot_challenge_2d_box.py:398 (zero_marked)
        """
        return self.take(self.conf.astype(np.int64) != 0)

    def duplicate_mask(self) -> np.ndarray:
        """(N,) bool, True on every row whose (frame, id) pair occurred on an earlier row."""
        if len(self) == 0:
            return np.zeros(0, dtype=bool)
        key = self.frame.astype(np.int64) * (int(self.id.max()) + 1) + self.id
        n_keys = int(key.max()) + 1
        if int(key.min()) >= 0 and dense_keys(n_keys, len(key)) and np.bincount(key, minlength=n_keys).max() <= 1:
            return np.zeros(len(self), dtype=bool)  # the usual case, found without a sort
        _, first = np.unique(key, return_index=True)
        mask = np.ones(len(self), dtype=bool)
        mask[first] = False
        return mask


@dataclass(frozen=True, slots=True, eq=False)
class FrameContext:
    """What the tracker gets for one frame.

    Attributes:
        index: frame number (1-based, increasing).
        points: (N, 2) float64 detected points, px. Points outside the image are kept and tracked like
            any other (a head cut by the border is localised a little outside it, and detections of a
            padded or cropped image are in its own coordinates); only NaN and infinity are refused.
        scores: (N,) float64 detection confidences in [0, 1].
        altitude_m: flight altitude above ground for the altitude-aware gate, if known.
        warp: (2, 3) affine map from the previous frame's image to this one (camera motion).
        image: the frame itself (H, W, 3) uint8, for the crop classifier and correlation filters.
        features: the localiser's (C, h, w) feature map, for the correlation filters.
        frame_size: (width, height) of the image, px, when known: tracks that coast out of it have
            left the view.
    """

    index: int
    points: np.ndarray
    scores: np.ndarray
    altitude_m: float | None = None
    warp: np.ndarray | None = None
    image: np.ndarray | None = None
    features: np.ndarray | None = None
    frame_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        _check("points", self.points, (None, 2), np.floating)
        _check("scores", self.scores, (len(self.points),), np.floating)
        if not (np.isfinite(self.points).all() and np.isfinite(self.scores).all()):
            raise ValueError(f"frame {self.index}: NaN or infinite detection")
        if self.altitude_m is not None and not (np.isfinite(self.altitude_m) and self.altitude_m > 0):
            raise ValueError(f"frame {self.index}: altitude must be a positive number of metres, got {self.altitude_m}")
        if self.warp is not None:
            _check("warp", self.warp, (2, 3), np.floating)
        if self.frame_size is not None and not (len(self.frame_size) == 2 and min(self.frame_size) > 0):
            raise ValueError(f"frame {self.index}: frame_size must be a positive (width, height), "
                             f"got {self.frame_size}")

    @classmethod
    def from_localiser(cls, index: int, rgb: np.ndarray, found: np.ndarray, features: np.ndarray | None = None,
                       altitude_m: float | None = None, warp: np.ndarray | None = None) -> FrameContext:
        """A frame from the localiser's output: ``found`` (N, 3) rows of x, y, confidence, and its
        feature map, with the RGB frame itself (for the crop classifier) and its size.

        >>> ctx = FrameContext.from_localiser(1, np.zeros((4, 6, 3), np.uint8), np.array([[1.0, 2.0, 0.9]]))
        >>> ctx.points.tolist(), ctx.scores.tolist(), ctx.frame_size
        ([[1.0, 2.0]], [0.9], (6, 4))
        """
        return cls(index, found[:, :2].astype(np.float64), found[:, 2].astype(np.float64), altitude_m=altitude_m,
                   warp=warp, image=rgb, features=features, frame_size=(rgb.shape[1], rgb.shape[0]))

    @classmethod
    def of(cls, index: int, points: np.ndarray, scores: np.ndarray | None = None, **extra: object) -> FrameContext:
        """A frame from array-likes (scores default to 1).

        >>> FrameContext.of(1, [[1, 2]]).points.tolist()
        [[1.0, 2.0]]
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        sc = np.ones(len(pts)) if scores is None else np.asarray(scores, dtype=np.float64)
        return cls(index, pts, sc, **extra)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True, eq=False)
class TrackedPoints:
    """The tracker's output for one frame: confirmed tracks only.

    Attributes:
        frame: the frame number.
        id: (K,) int64 track ids, 1, 2, ... in order of confirmation.
        xy: (K, 2) float64 positions, px.
        score: (K,) float64 confidence: the last matched detection's, times the fading of a
            coasting track and the evidence factor where the configuration asks for them.
        coasting: (K,) bool, True for a track shown without a detection in this frame.
    """

    frame: int
    id: np.ndarray
    xy: np.ndarray
    score: np.ndarray
    coasting: np.ndarray

    def __len__(self) -> int:
        return len(self.id)


@dataclass(frozen=True, slots=True, eq=False)
class TrackRows:
    """Every track of a tracker after one frame, tentative ones included (``Tracker.rows``).

    Attributes:
        frame: the frame just stepped.
        key: (T,) int64 a number naming each track from its birth (unlike ids, which come with
            confirmation, every track has one).
        id: (T,) int64 the track's id, 0 while tentative.
        xy: (T, 2) float64 where the track is: its corrected position where it was matched in this
            frame, its prediction where not.
        predicted: (T, 2) float64 its prediction for this frame, before any detection.
        matched: (T,) bool matched in this frame (by a detection, or carried by its correlation filter).
        score: (T,) float64 the confidence of its last matched detection.
        hits: (T,) int64 frames matched so far.
        misses: (T,) int64 frames since its last match.
    """

    frame: int
    key: np.ndarray
    id: np.ndarray
    xy: np.ndarray
    predicted: np.ndarray
    matched: np.ndarray
    score: np.ndarray
    hits: np.ndarray
    misses: np.ndarray

    def __len__(self) -> int:
        return len(self.key)
