"""Rendering one frame: the ground through the camera, people on it, canopies above, a sensor.

Per frame, whatever the crowd size:

1. the ground mosaic is warped into the image by the ground plane's homography (one
   ``cv2.warpPerspective`` from the mipmap level whose resolution matches the frame's ground
   sampling distance, so high flights do not alias);
2. people are drawn as analytic shapes (a shadow on the ground along the sun, an ellipse of
   shoulders at 1.4 m, a round head at 1.7 m) evaluated on one small patch per person, all people at
   once: an (N, P, P) array of coverage, composited by flat-index writes (no loop over people);
3. the canopy layer (tree crowns, awnings) is warped at its height, 6 m, and laid over them; a
   person is visible when their head is inside the image and the canopy along the line of sight
   is open;
4. the sensor: motion blur along the image motion when the drone moves fast, exposure drift,
   vignetting and noise.

Ground truth is the projection of each head (``geo.camera.HEAD_HEIGHT_M``) through the same
camera, so it is exact by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from crowdtrack.errors import require
from crowdtrack.geo.camera import (
    HEAD_HEIGHT_M,
    Intrinsics,
    Pose,
    in_view,
    pixel_to_ground,
    plane_homography,
    project,
    to_opencv,
)
from crowdtrack.sim.scene import SHADOW_DIRECTION, SHADOW_PER_HEIGHT, Scene

#: Heights of the drawn parts, m.
SHOULDER_HEIGHT_M = 1.4
CANOPY_HEIGHT_M = 6.0
#: Margin of the cached noise frames, px: each frame adds a view shifted by up to this much.
NOISE_MARGIN = 64


@dataclass(frozen=True, slots=True)
class PeopleLook:
    """How people look.

    Attributes:
        shoulder_width_m: across the shoulders (a person is about 0.5 m across).
        head_diameter_m: of the head seen from above.
        dark_clothes: share of people in dark clothes (with ``dark_ground``: low contrast).
        shadow_strength: how much a shadow darkens the ground (0: no shadows); shadows fall the way
            the scene's do (``scene.SHADOW_DIRECTION``, ``SHADOW_PER_HEIGHT``).
    """

    shoulder_width_m: float = 0.46
    head_diameter_m: float = 0.21
    dark_clothes: float = 0.2
    shadow_strength: float = 0.3

    def __post_init__(self) -> None:
        require(self, ("shoulder_width_m", "head_diameter_m"), lambda v: v > 0, "> 0")
        require(self, ("dark_clothes", "shadow_strength"), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")


@dataclass(frozen=True, slots=True)
class Imaging:
    """The sensor and its failings.

    Attributes:
        noise_std: sensor noise, grey levels.
        exposure_drift: amplitude of the slow gain change (0.1: +-10 %).
        vignetting: darkening at the image corners (0.3: corners at 70 %).
        motion_blur: exposure time as a fraction of the frame interval (0: no blur).
    """

    noise_std: float = 3.0
    exposure_drift: float = 0.08
    vignetting: float = 0.25
    motion_blur: float = 0.5

    def __post_init__(self) -> None:
        require(self, ("noise_std", "exposure_drift", "motion_blur"), lambda v: v >= 0, ">= 0")
        require(self, ("vignetting",), lambda v: 0.0 <= v < 1.0, "in [0, 1)")


@dataclass(frozen=True, slots=True, eq=False)
class Appearance:
    """Per-person colours (N, 3) RGB floats 0-255, and phases of their slow change."""

    hair: np.ndarray
    clothes: np.ndarray
    phase: np.ndarray

    @classmethod
    def random(cls, n: int, look: PeopleLook, rng: np.random.Generator) -> Appearance:
        """Hair from black to blond and grey, clothes of any colour, some dark."""
        hair_palette = np.array([[25, 20, 18], [60, 40, 25], [110, 75, 40], [190, 160, 100], [150, 150, 150],
                                 [40, 30, 28]], dtype=float)
        hair = hair_palette[rng.integers(0, len(hair_palette), n)] * rng.uniform(0.85, 1.15, (n, 1))
        hue = rng.uniform(0, 180, n).astype(np.uint8)
        hsv = np.stack([hue, rng.integers(40, 220, n).astype(np.uint8), rng.integers(90, 250, n).astype(np.uint8)], 1)
        clothes = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0].astype(float)
        dark = rng.random(n) < look.dark_clothes  # dark clothes, and dark hair or a dark hood with them
        clothes[dark] = rng.uniform(15, 45, (int(dark.sum()), 3))
        hair[dark] = rng.uniform(12, 35, (int(dark.sum()), 1)) * np.array([1.0, 0.9, 0.85])
        return cls(np.clip(hair, 0, 255), clothes, rng.uniform(0, 2 * math.pi, n))


def visible_heads(intr: Intrinsics, pose: Pose, scene: Scene, xy: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 2) head pixels of people at ground ``xy``, (N,) whether each is in the image (and in front
    of the camera), and (N,) whether each is visible: in the image and not under a canopy along the
    line of sight."""
    heads, depth = project(intr, pose, np.column_stack([xy, np.full(len(xy), HEAD_HEIGHT_M)]))
    inside = in_view(intr, heads, depth)
    if not inside.any():
        return heads, inside, inside
    t = (CANOPY_HEIGHT_M - HEAD_HEIGHT_M) / (pose.alt_m - HEAD_HEIGHT_M)  # share of the way up to the camera
    sight = xy + t * (pose.centre[:2] - xy)  # where the line of sight crosses the canopy plane
    return heads, inside, inside & ~scene.occluded(sight)


class Renderer:
    """Renders frames of one clip: a scene, a camera, how people look and the sensor."""

    def __init__(self, scene: Scene, intrinsics: Intrinsics, look: PeopleLook, imaging: Imaging, seed: int) -> None:
        self.scene, self.intr, self.look, self.imaging = scene, intrinsics, look, imaging
        self.seed = seed
        self._levels = [scene.image]
        self._canopy_rgb = [np.ascontiguousarray(scene.canopy[..., :3])]
        self._canopy_alpha = [np.ascontiguousarray(scene.canopy[..., 3])]
        while min(self._levels[-1].shape[:2]) > 256:  # mipmaps, built once
            self._levels.append(cv2.pyrDown(self._levels[-1]))
            self._canopy_rgb.append(cv2.pyrDown(self._canopy_rgb[-1]))
            self._canopy_alpha.append(cv2.pyrDown(self._canopy_alpha[-1]))
        self._canopy_boxes = self._canopy_corners()
        w, h = intrinsics.width, intrinsics.height
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx + 0.5 - w / 2) ** 2 + (yy + 0.5 - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        vignette = np.round((1.0 - imaging.vignetting * r2) * 255.0).astype(np.uint8)
        self._vignette = np.ascontiguousarray(np.repeat(vignette[..., None], 3, axis=2))
        self._noise = self._noise_bank(np.random.default_rng(seed)) if imaging.noise_std > 0 else []

    def _noise_bank(self, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
        """Two frames of sensor noise (a margin larger than the image), split into what it adds and
        what it takes away, so each frame adds a shifted view of one with two saturating uint8 passes.

        The noise is mostly shared by the three channels and correlated over about a pixel, as
        demosaiced sensor noise is (which is also why it survives the codec: independent per-pixel
        noise of the same strength is mostly removed by H.264)."""
        h, w = self.intr.height + NOISE_MARGIN, self.intr.width + NOISE_MARGIN
        bank = []
        for _ in range(2):
            grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, (h, w)).astype(np.float32), (0, 0), 0.8)
            grain *= 1.0 / float(grain.std())
            colour = rng.normal(0.0, 0.3, (h, w, 3)).astype(np.float32)
            noise = np.round((grain[..., None] * 0.95 + colour) * self.imaging.noise_std)
            bank.append((np.clip(noise, 0, 255).astype(np.uint8), np.clip(-noise, 0, 255).astype(np.uint8)))
        return bank

    def _mosaic_to_image(self, pose: Pose, level: int, height_m: float) -> np.ndarray:
        """3 x 3 map from OpenCV pixels of mipmap ``level`` to OpenCV pixels of the frame."""
        s = self.scene
        mpp, half = s.metres_per_px * 2**level, 0.5 * s.metres_per_px
        # pyrDown keeps input pixel 2i at output pixel i: centre i of level l sits at 2^l i + 0.5 level-0 pixels
        to_metres = np.array([[mpp, 0.0, s.west_m + half], [0.0, -mpp, s.north_m - half], [0.0, 0.0, 1.0]])
        return to_opencv() @ plane_homography(self.intr, pose, height_m) @ to_metres

    def _warp(self, levels: list[np.ndarray], pose: Pose, height_m: float, border: int,
              box: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """A layer as the camera sees it at ``height_m``; only the (x0, y0, x1, y1) part when ``box`` is given."""
        gsd = (pose.alt_m - height_m) / self.intr.fx  # metres per image pixel at the image centre
        level = int(np.clip(math.floor(math.log2(max(gsd / self.scene.metres_per_px, 1.0))), 0, len(levels) - 1))
        x0, y0, x1, y1 = box or (0, 0, self.intr.width, self.intr.height)
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        return cv2.warpPerspective(levels[level], shift @ self._mosaic_to_image(pose, level, height_m),
                                   (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=border)

    def render(self, pose: Pose, xy: np.ndarray, heading: np.ndarray, moving: np.ndarray, look: Appearance,
               frame: int, previous: Pose | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One frame: (H, W, 3) uint8 RGB image, (N, 2) head pixels, (N,) in the image, (N,) visible.

        Args:
            pose: the camera.
            xy: (N, 2) east/north of the people present, m.
            heading: (N,) where they face, radians clockwise from north.
            moving: (N,) walking (their shoulders sway).
            look: their colours (N rows).
            frame: 0-based frame number (appearance change, noise seed).
            previous: the previous frame's pose, for motion blur.
        """
        image = self._warp(self._levels, pose, 0.0, cv2.BORDER_REFLECT)
        heads, in_image, visible = visible_heads(self.intr, pose, self.scene, xy)
        if len(xy):
            self._draw_people(image, pose, xy, heading, moving, look, frame)
        self._draw_canopy(image, pose)
        image = self._sensor(image, pose, frame, previous)
        return image, heads, in_image, visible

    def _canopy_corners(self) -> np.ndarray:
        """(B, 4, 2) east/north corners of the boxes around the canopy's connected parts (set-up only)."""
        level = min(2, len(self._canopy_alpha) - 1)
        mask = (self._canopy_alpha[level] > 0).astype(np.uint8)
        count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        s, mpp = self.scene, self.scene.metres_per_px * 2**level
        x, y, w, h = (stats[1:, k].astype(float) for k in range(4))
        west, east = s.west_m + (x - 1) * mpp, s.west_m + (x + w + 1) * mpp
        north, south = s.north_m - (y - 1) * mpp, s.north_m - (y + h + 1) * mpp
        corners = np.stack([np.stack([west, north], 1), np.stack([east, north], 1), np.stack([east, south], 1),
                            np.stack([west, south], 1)], 1)
        return corners.reshape(count - 1, 4, 2)

    def _canopy_rects(self, pose: Pose) -> list[tuple[int, int, int, int]]:
        """Image rectangles (x0, y0, x1, y1) that hold canopy in this view, merged where they overlap."""
        boxes = self._canopy_boxes
        if len(boxes) == 0:
            return []
        uv, depth = project(self.intr, pose, np.column_stack([boxes.reshape(-1, 2), np.full(boxes.size // 2,
                                                                                          CANOPY_HEIGHT_M)]))
        uv, depth = uv.reshape(-1, 4, 2), depth.reshape(-1, 4)
        lo, hi = np.floor(uv.min(axis=1)), np.ceil(uv.max(axis=1))
        w, h = self.intr.width, self.intr.height
        lo, hi = np.clip(lo, 0, [w, h]).astype(int), np.clip(hi, 0, [w, h]).astype(int)
        seen = (depth > 0).all(axis=1) & (hi[:, 0] > lo[:, 0]) & (hi[:, 1] > lo[:, 1])
        rects = [tuple(r) for r in np.concatenate([lo, hi], axis=1)[seen].tolist()]
        merged: list[tuple[int, int, int, int]] = []
        while rects:  # a loop over the few canopies in view
            x0, y0, x1, y1 = rects.pop()
            joined = True
            while joined:
                joined = False
                for r in list(merged):
                    if r[0] < x1 and x0 < r[2] and r[1] < y1 and y0 < r[3]:
                        merged.remove(r)
                        x0, y0, x1, y1 = min(x0, r[0]), min(y0, r[1]), max(x1, r[2]), max(y1, r[3])
                        joined = True
            merged.append((x0, y0, x1, y1))
        return merged

    def _draw_canopy(self, image: np.ndarray, pose: Pose) -> None:
        """Tree crowns and awnings over everything, warped and blended only where they are."""
        for x0, y0, x1, y1 in self._canopy_rects(pose):
            box = (x0, y0, x1, y1)
            alpha = self._warp(self._canopy_alpha, pose, CANOPY_HEIGHT_M, cv2.BORDER_CONSTANT, box)
            rgb = self._warp(self._canopy_rgb, pose, CANOPY_HEIGHT_M, cv2.BORDER_CONSTANT, box)
            cover = alpha.astype(np.float32) * np.float32(1.0 / 255.0)
            image[y0:y1, x0:x1] = cv2.blendLinear(rgb, np.ascontiguousarray(image[y0:y1, x0:x1]), cover, 1.0 - cover)

    def _draw_people(self, image: np.ndarray, pose: Pose, xy: np.ndarray, heading: np.ndarray, moving: np.ndarray,
                     look: Appearance, frame: int) -> None:
        lk, n = self.look, len(xy)
        shadow_dir = np.array(SHADOW_DIRECTION)  # the same sun as the scene's
        shadow_len = SHOULDER_HEIGHT_M * SHADOW_PER_HEIGHT
        sway = np.where(moving, 0.18 * np.sin(frame * 0.9 + look.phase), 0.0)  # the gait turns the shoulders
        colour_change = 1.0 + 0.05 * np.sin(frame * 0.05 + look.phase)[:, None]
        parts = [  # (centre height, offset on the ground, half length along / across the axis, axis angle)
            (0.0, shadow_dir * shadow_len / 2, shadow_len / 2 + lk.shoulder_width_m / 3, lk.shoulder_width_m / 2.5,
             np.full(n, math.atan2(shadow_dir[0], shadow_dir[1]))),
            (SHOULDER_HEIGHT_M, np.zeros(2), lk.shoulder_width_m / 2, lk.shoulder_width_m / 3.4, heading + sway
             + math.pi / 2),
            (HEAD_HEIGHT_M, np.zeros(2), lk.head_diameter_m / 2, lk.head_diameter_m / 2, heading),
        ]
        flat = image.reshape(-1, 3)  # a view: writes go into the frame
        h, w = image.shape[:2]
        for k, (height, shift, along, across, angle) in enumerate(parts):  # three layers, each for all people
            centre = xy + shift
            uv, depth = project(self.intr, pose, np.column_stack([centre, np.full(n, height)]))
            px_per_m = self.intr.fx / np.maximum(depth, 1e-6)
            # the axis of the part in the image: project a point 1 m along it
            tip, _ = project(self.intr, pose, np.column_stack([centre + np.stack([np.sin(angle), np.cos(angle)], 1),
                                                               np.full(n, height)]))
            axis = tip - uv
            axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
            size = int(math.ceil(2 * along * float(px_per_m.max()))) + 3
            grid = np.arange(size) - size // 2
            cx, cy = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
            px = cx[:, None, None] + grid[None, None, :]
            py = cy[:, None, None] + grid[None, :, None]
            frac = (uv - np.floor(uv) - 0.5).astype(np.float32)  # pixel centres relative to the part's centre
            g = grid.astype(np.float32)
            dx = g[None, None, :] - frac[:, 0, None, None]
            dy = g[None, :, None] - frac[:, 1, None, None]
            ax = axis.astype(np.float32)
            inv_along = (1.0 / (along * px_per_m)).astype(np.float32)[:, None, None]
            inv_across = (1.0 / (across * px_per_m)).astype(np.float32)[:, None, None]
            a_along = (dx * ax[:, 0, None, None] + dy * ax[:, 1, None, None]) * inv_along
            a_across = (dy * ax[:, 0, None, None] - dx * ax[:, 1, None, None]) * inv_across
            radius = np.sqrt(a_along * a_along + a_across * a_across)
            edge_px = (np.minimum(along, across) * px_per_m).astype(np.float32)  # soft edge one pixel wide
            cover = (1.0 - radius) * edge_px[:, None, None] + 0.5
            keep = ((cover > 0) & (px >= 0) & (px < w) & (py >= 0) & (py < h) & (depth > 0)[:, None, None]).ravel()
            at = keep.nonzero()[0]
            idx = (py * w + px).ravel().take(at)
            a = np.minimum(cover.ravel().take(at), 1.0)[:, None]
            who = at // (size * size)
            under = flat[idx].astype(np.float32)
            if k == 0:
                mixed = under * (1.0 - lk.shadow_strength * a)
            else:
                colour = (look.clothes if k == 1 else look.hair) * colour_change
                mixed = under * (1.0 - a) + colour[who].astype(np.float32) * a
            flat[idx] = np.clip(mixed + 0.5, 0, 255).astype(np.uint8)

    def _sensor(self, image: np.ndarray, pose: Pose, frame: int, previous: Pose | None) -> np.ndarray:
        """Motion blur, exposure drift with vignetting, noise: a few SIMD passes on uint8."""
        im = self.imaging
        if previous is not None and im.motion_blur > 0:
            image = self._motion_blur(image, pose, previous)
        gain = 1.0 + im.exposure_drift * math.sin(2 * math.pi * frame / 250.0 + self.seed)
        image = cv2.multiply(image, self._vignette, scale=gain / 255.0)
        if self._noise:
            rng = np.random.default_rng((self.seed, frame))
            add, take = self._noise[int(rng.integers(len(self._noise)))]
            oy, ox = (int(v) for v in rng.integers(0, NOISE_MARGIN, 2))
            h, w = image.shape[:2]
            image = cv2.subtract(cv2.add(image, add[oy:oy + h, ox:ox + w]), take[oy:oy + h, ox:ox + w])
        return image

    def _motion_blur(self, image: np.ndarray, pose: Pose, previous: Pose) -> np.ndarray:
        """Blur along the image motion of the ground under the image centre during the exposure."""
        centre = np.array([[self.intr.width / 2, self.intr.height / 2]])
        ground = pixel_to_ground(self.intr, previous, centre)
        moved, _ = project(self.intr, pose, np.column_stack([ground, [0.0]]))
        shift = (moved - centre)[0] * self.imaging.motion_blur
        length = float(np.hypot(*shift))
        if not np.isfinite(length) or length < 1.5:
            return image
        size = int(math.ceil(length)) | 1
        kernel = np.zeros((size, size), np.float32)
        c = size // 2
        cv2.line(kernel, (round(c - shift[0] / 2), round(c - shift[1] / 2)),
                 (round(c + shift[0] / 2), round(c + shift[1] / 2)), 1.0, 1)
        return cv2.filter2D(image, -1, kernel / kernel.sum())
