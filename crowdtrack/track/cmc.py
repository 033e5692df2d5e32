"""Camera motion compensation (CMC): the image motion of the ground from one frame to the next.

The paper adopts BoT-SORT's global motion compensation: sparse corners (``goodFeaturesToTrack``)
in the previous frame, followed into the current one by pyramidal Lucas-Kanade optical flow, on
a downscaled grey image (factor 2 for 1080p, 4 for 4K in the paper), and a partial affine
transform (rotation, uniform scale, translation) fitted to the matches by RANSAC. The tracker
applies it to every track's Kalman state before association (``FrameContext.warp``,
``kalman.warp``).

Decisions (the authors' ``SparseOpticalFlow`` and ``apply_warp`` differ as each point says):

* **The whole translation, once.** A warp fitted on the image downscaled by s maps full-size
  points by the same linear part and s times the translation, plus a term for OpenCV's
  integer-centred pixels (``full_size_warp``; crowdtrack's pixel centres are at i + 1/2). The
  authors' code scales the translation by s and then halves it again when applying it.
* **Velocity warped too.** The state's velocity is a difference of positions, so it takes the linear
  part of the warp (``kalman.warp``); the authors' code moves the position only.
* **A failure flag, then the identity.** When too few corners are found, followed or kept by
  RANSAC (``CmcConfig.min_inliers``), or the fit is implausible (a zoom beyond
  ``max_scale_change`` in one frame), the estimate is the identity and ``CameraMotion.ok`` is False,
  so the tracker predicts as without CMC instead of jumping (the authors' code crashes when the fit
  fails). The first frame has no previous one: identity, ``ok`` False.
* **People left out.** Walking people are corners that move on their own; RANSAC drops most of
  them, and corners within ``exclude_radius_px`` of the frame's detections can be left out before
  the fit (``CameraMotionEstimator.update(..., exclude=points)``), which matters in dense crowds.
* **Frames 1 -> 2 compensated** (the authors' code skips them): the first call stores its corners.

Cost: one ``goodFeaturesToTrack`` and one LK call per frame on the small image, a few ms at 1080p
(``benchmarks/cmc_speed.py``); the warp of the tracks is three array operations whatever their
number.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from crowdtrack.errors import ConfigError, require
from crowdtrack.track.assign import gated_pairs


@dataclass(frozen=True, slots=True)
class CmcConfig:
    """Knobs of the motion estimate (defaults: crowdtrack's; ``AUTHORS_CMC``: the authors' values).

    Attributes:
        downscale: shrink the image by this factor first; 0 picks the paper's: 2 up to 1080p
            (width <= 2000), 4 above.
        max_corners: corners sought (the authors': 1000 every frame).
        quality_level: ``goodFeaturesToTrack``'s minimal accepted corner quality (the authors': 0.01).
        min_distance_px: least spacing of corners, in small-image px (the authors': 1; wider spreads
            fewer corners over the whole image).
        block_size: corner detector's window (the authors': 3).
        lk_window_px: Lucas-Kanade window side, small-image px (the authors': OpenCV's default 21).
        lk_levels: pyramid levels above the image (OpenCV's default 3).
        ransac_threshold_px: largest reprojection error of an inlier, small-image px (OpenCV's 3).
        min_inliers: fewer RANSAC inliers than this is a failure (identity, ``ok`` False).
        max_scale_change: a fitted zoom outside [1 / this, this] in one frame is a failure.
        exclude_radius_px: corners this close to an excluded point (a detected person), full-size px,
            are not used.
        redetect_below: keep following the inlier corners from frame to frame and look for new ones
            only when fewer than this share of ``max_corners`` is left (0: new corners every frame,
            as the authors' code). The corner search costs about as much as the flow of a thousand
            corners, so this is what makes CMC cheap.
    """

    downscale: float = 0.0
    max_corners: int = 400
    quality_level: float = 0.01
    min_distance_px: float = 8.0
    block_size: int = 3
    lk_window_px: int = 15
    lk_levels: int = 3
    ransac_threshold_px: float = 3.0
    min_inliers: int = 12
    max_scale_change: float = 1.2
    exclude_radius_px: float = 20.0
    redetect_below: float = 0.6

    def __post_init__(self) -> None:
        require(self, ("downscale", "exclude_radius_px"), lambda v: v >= 0, ">= 0")
        require(self, ("quality_level", "min_distance_px", "ransac_threshold_px"), lambda v: v > 0, "> 0")
        require(self, ("max_corners", "block_size", "lk_window_px", "min_inliers"), lambda v: v >= 3, ">= 3")
        require(self, ("lk_levels",), lambda v: v >= 0, ">= 0")
        require(self, ("redetect_below",), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        if self.max_scale_change <= 1.0:
            raise ConfigError("max_scale_change", f"must be > 1, got {self.max_scale_change}")

    def factor_for(self, width: int) -> float:
        """The downscale factor used for images ``width`` px wide."""
        if self.downscale:
            return self.downscale
        return 2.0 if width <= 2000 else 4.0


@dataclass(frozen=True, slots=True, eq=False)
class CameraMotion:
    """The motion of the ground's image from the previous frame to this one.

    Attributes:
        warp: (2, 3) similarity ``p_now = warp[:, :2] @ p_before + warp[:, 2]``, full-size px; the
            identity when ``ok`` is False.
        ok: the estimate is usable (enough inliers, plausible zoom).
        corners: corners sought in the previous frame.
        tracked: corners followed into this frame.
        inliers: corners RANSAC kept.
    """

    warp: np.ndarray
    ok: bool
    corners: int = 0
    tracked: int = 0
    inliers: int = 0

    @property
    def scale(self) -> float:
        """Zoom of the warp (1: none)."""
        return float(np.hypot(self.warp[0, 0], self.warp[1, 0]))

    @property
    def rotation_deg(self) -> float:
        """Rotation of the image, degrees counter-clockwise on screen (y down: clockwise in the world)."""
        return float(np.degrees(np.arctan2(self.warp[1, 0], self.warp[0, 0])))


IDENTITY = np.eye(2, 3)


def _grey(image: np.ndarray) -> np.ndarray:
    """uint8 grey from an (H, W, 3) RGB or (H, W) grey image."""
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return image


def full_size_warp(small: np.ndarray, factor: float) -> np.ndarray:
    """A warp OpenCV fitted on the image shrunk by ``factor``, as a warp of crowdtrack's full-size pixels.

    crowdtrack's pixel coordinates are continuous (pixel i covers [i, i + 1), ``geo.camera``);
    OpenCV's put pixel centres on integers, so a full-size point p lies at ``q = p / s - 1/2`` of the
    small image (shrunk with ``INTER_AREA``). With ``q' = A q + t`` there:
    ``p' = s (q' + 1/2) = A p + s t + (s / 2) (I - A) 1``.

    >>> w = full_size_warp(np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -2.0]]), 2.0)  # a shift of (1, -2) small px
    >>> w.tolist()
    [[1.0, 0.0, 2.0], [0.0, 1.0, -4.0]]
    """
    out = small.copy()
    out[:, 2] = factor * small[:, 2] + (factor / 2.0) * (np.eye(2) - small[:, :2]).sum(axis=1)
    return out


class CameraMotionEstimator:
    """Frame-to-frame camera motion from the images alone, one call per frame.

    >>> rng = np.random.default_rng(0)
    >>> texture = cv2.GaussianBlur(rng.integers(0, 255, (240, 320), dtype=np.uint8), (0, 0), 2)
    >>> cmc = CameraMotionEstimator(CmcConfig(downscale=1))
    >>> cmc.update(texture).ok  # no previous frame yet
    False
    >>> shifted = cv2.warpAffine(texture, np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]]), (320, 240))
    >>> motion = cmc.update(shifted)
    >>> motion.ok, np.round(motion.warp[:, 2], 1).tolist()
    (True, [3.0, -2.0])
    """

    def __init__(self, config: CmcConfig = CmcConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame (the next call returns the identity)."""
        self._previous: np.ndarray | None = None
        self._corners = np.zeros((0, 1, 2), np.float32)  # OpenCV's (N, 1, 2), small-image px
        self._shape: tuple[int, ...] | None = None

    def update(self, image: np.ndarray, exclude: np.ndarray | None = None) -> CameraMotion:
        """The motion from the previous call's image to ``image`` (RGB or grey uint8, full size).

        Args:
            image: this frame.
            exclude: (N, 2) full-size points (this frame's detections): corners around them are not
                followed into the next frame; people move on their own.

        Raises:
            ValueError: when the image is not (H, W) or (H, W, 3) uint8, or its size changed.
        """
        if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
            raise ValueError(f"CMC needs an (H, W) or (H, W, 3) uint8 image, got {image.dtype} {image.shape}")
        if self._shape is not None and image.shape[:2] != self._shape:
            raise ValueError(f"frame size changed from {self._shape} to {image.shape[:2]}")
        cfg = self.config
        self._shape = image.shape[:2]
        factor = cfg.factor_for(image.shape[1])
        grey = _grey(image)
        if factor != 1.0:
            size = (max(1, round(grey.shape[1] / factor)), max(1, round(grey.shape[0] / factor)))
            grey = cv2.resize(grey, size, interpolation=cv2.INTER_AREA)
        motion, followed = self._fit(grey, factor)
        people = None
        if exclude is not None and len(exclude) and cfg.exclude_radius_px > 0:
            people = np.asarray(exclude, dtype=np.float64) / factor - 0.5  # OpenCV's pixels of the small image
            followed = followed[_away_from(followed.reshape(-1, 2), people, cfg.exclude_radius_px / factor)]
        if cfg.redetect_below == 0 or len(followed) < cfg.redetect_below * cfg.max_corners:
            followed = self._more_corners(grey, followed, people, factor)
        self._previous, self._corners = grey, followed
        return motion

    def _more_corners(self, grey: np.ndarray, kept: np.ndarray, people: np.ndarray | None,
                      factor: float) -> np.ndarray:
        """``kept`` corners plus new ones up to ``max_corners``, away from them and from ``people``."""
        cfg = self.config
        if cfg.redetect_below == 0:
            kept = kept[:0]  # the authors' way: all new
        mask = None
        if people is not None or len(kept):
            # One pixel per point to avoid, grown into discs by one dilation: no loop over points.
            avoid = np.zeros(grey.shape, np.uint8)
            around = ((people, cfg.exclude_radius_px / factor), (kept.reshape(-1, 2), cfg.min_distance_px))
            for points, radius in around:
                if points is None or len(points) == 0:
                    continue
                at = np.rint(points).astype(np.int64)
                at = at[(at[:, 0] >= 0) & (at[:, 0] < grey.shape[1]) & (at[:, 1] >= 0) & (at[:, 1] < grey.shape[0])]
                spot = np.zeros(grey.shape, np.uint8)
                spot[at[:, 1], at[:, 0]] = 1
                r = max(1, round(radius))
                avoid |= cv2.dilate(spot, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
            mask = np.where(avoid > 0, 0, 255).astype(np.uint8)
        wanted = cfg.max_corners - len(kept)
        if wanted <= 0:
            return kept
        new = cv2.goodFeaturesToTrack(grey, wanted, cfg.quality_level, cfg.min_distance_px, mask=mask,
                                      blockSize=cfg.block_size, useHarrisDetector=False)
        if new is None:
            return kept
        return np.concatenate([kept, new.astype(np.float32)])

    def _fit(self, grey: np.ndarray, factor: float) -> tuple[CameraMotion, np.ndarray]:
        """This frame's motion and the corners followed into it (the inliers, where the fit held)."""
        cfg = self.config
        before, corners = self._previous, self._corners
        none = corners[:0]
        if before is None or len(corners) < cfg.min_inliers:
            return CameraMotion(IDENTITY.copy(), False, len(corners)), none
        window = (cfg.lk_window_px, cfg.lk_window_px)
        after, status, _ = cv2.calcOpticalFlowPyrLK(before, grey, corners, None, winSize=window,
                                                    maxLevel=cfg.lk_levels)
        found = status.ravel() == 1
        src, dst = corners.reshape(-1, 2)[found], after.reshape(-1, 2)[found]
        if len(src) < cfg.min_inliers:
            return CameraMotion(IDENTITY.copy(), False, len(corners), len(src)), none
        small, inlier = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC,
                                                     ransacReprojThreshold=cfg.ransac_threshold_px)
        kept = 0 if inlier is None else int(inlier.sum())
        if small is None or kept < cfg.min_inliers:
            return CameraMotion(IDENTITY.copy(), False, len(corners), len(src), kept), none
        motion = CameraMotion(full_size_warp(small, factor), True, len(corners), len(src), kept)
        if not 1.0 / cfg.max_scale_change <= motion.scale <= cfg.max_scale_change:
            return CameraMotion(IDENTITY.copy(), False, len(corners), len(src), kept), none
        inside = (dst[:, 0] >= 0) & (dst[:, 0] < grey.shape[1]) & (dst[:, 1] >= 0) & (dst[:, 1] < grey.shape[0])
        return motion, dst[(inlier.ravel() == 1) & inside].reshape(-1, 1, 2)


def _away_from(points: np.ndarray, avoid: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: points at least ``radius`` from every point of ``avoid`` (a gated search, no N x M matrix)."""
    near, _, _ = gated_pairs(points, np.full(len(points), radius), avoid)
    keep = np.ones(len(points), dtype=bool)
    keep[near] = False
    return keep


#: The authors' settings (``SparseOpticalFlow``): a thousand new corners every frame, OpenCV's LK window.
AUTHORS_CMC = CmcConfig(max_corners=1000, min_distance_px=1.0, lk_window_px=21, redetect_below=0.0)
