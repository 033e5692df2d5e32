"""Procedural ground scene for the synthetic drone-crowd renderer.

Why: people rendered over a flat colour teach a tracker nothing about what makes drone footage hard: textured
ground, head-like static clutter that a detector fires on in every frame, dark low-contrast ground, and trees or
awnings that hide people for a while. This module makes such a ground, seeded and in metres, for the renderer to
walk people over and to draw the canopy layer on top of.

How: textures are multi-octave value noise (low-resolution random arrays upscaled with ``cv2.resize``) whose cell
sizes are given in metres, so the scene looks alike at any ``metres_per_px``; features smaller than a pixel become
per-pixel noise of the smaller spread they would average to. A material label map (grass, pavement, gravel, paths,
water, roofs) comes from rotated rectangles, curves and blobs drawn with ``cv2.fillPoly`` / ``cv2.polylines`` and
from thresholded noise; per-material look-up tables (``cv2.LUT``) turn it into colour, noise amplitudes and
patterns (paving slabs and mowing stripes are small tiles rotated over the mosaic with ``cv2.warpAffine``), all in
whole-array operations. Roofs, canopies and clutter cast shadows along :data:`SHADOW_DIRECTION`; canopies, roofs
and clutter are painted one small window per object. ``dark_ground`` is applied last, to the canopy as well, so the
scene stays coherent. The only randomness is ``np.random.default_rng(seed)``, and clutter comes last, so changing
``clutter_per_100m2`` leaves the rest of the scene as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from crowdtrack.errors import ConfigError, require

MAX_PIXELS = 60_000_000
SHADOW_DIRECTION = (0.6, 0.8)  # unit (east, north) vector along which shadows fall: the sun is in the south-west
SHADOW_PER_HEIGHT = 0.8  # shadow length per metre of object height (sun about 51 degrees high)
SHADOW_GAIN = 0.55  # what a full ground shadow multiplies the brightness by (plus a slight blue cast)

GRASS, PAVEMENT, GRAVEL, SAND, ASPHALT, WATER, ROOF = range(7)
# per material: base RGB, relative ~8 m brightness patches, ~30 m dry/dirty tint, grey levels of 0.6 m noise and grain
_PALETTE = [(82, 112, 50), (156, 152, 144), (150, 145, 134), (188, 168, 130), (82, 83, 86), (44, 80, 84), (90, 90, 92)]
_PATCHES = [0.10, 0.035, 0.06, 0.06, 0.05, 0.05, 0]
_DRY = [16, 5, 6, 6, 2, -3, 0]
_MID = [11, 4, 6, 12, 4, 1, 0]
_GRAIN = [34, 12, 60, 18, 16, 1.5, 0]
_DRY_TINT = (1.0, 0.6, 0.1)
_SHADOW_PX = np.array([SHADOW_DIRECTION[0], -SHADOW_DIRECTION[1]], np.float32)  # shadow direction in (col, row)
_TREE_GREENS = [(46, 70, 36), (60, 88, 42), (78, 102, 48), (40, 60, 40), (88, 62, 52)]  # the last, copper, is rare
_ROOFS = {True: [(150, 78, 58), (122, 64, 50), (64, 66, 70), (104, 88, 74), (46, 47, 52)],  # gable
          False: [(168, 168, 165), (96, 98, 100), (52, 53, 56), (200, 198, 192)]}  # flat
_AWNINGS = [(180, 40, 38), (236, 232, 222), (36, 96, 60), (40, 70, 140), (214, 170, 60)]
# clutter: probability, diameter range (m), height (m), colours, outline wobble, stain (darkens instead of covering)
_CLUTTER = [(0.30, (0.40, 0.60), 0.9, [(42, 44, 46), (36, 58, 42), (70, 72, 74)], 0.0, False),  # bins
            (0.20, (0.25, 0.32), 0.8, [(84, 84, 88), (50, 50, 54), (184, 184, 178)], 0.0, False),  # bollards
            (0.25, (0.40, 0.60), 0.4, [(38, 60, 30), (52, 74, 36), (30, 48, 28)], 0.09, False),  # bushes
            (0.25, (0.30, 0.60), 0.0, [(0.45,) * 3, (0.55,) * 3, (0.62,) * 3], 0.12, True)]  # stains


@dataclass(frozen=True, slots=True)
class SceneConfig:
    """Procedural ground scene. All lengths in metres."""

    clutter_per_100m2: float = 0.3  # head-like static objects (bins, bollards, small bushes, dark spots) per 100 m^2
    occluder_fraction: float = 0.03  # share of the ground under tree canopies / awnings (0 = none)
    dark_ground: float = 0.0  # 0..1: darkens and desaturates the ground (low-contrast knob)
    water: bool = True  # allow ponds/canals
    roofs: bool = True  # allow building roofs

    def __post_init__(self) -> None:
        require(self, ("clutter_per_100m2",), lambda v: 0 <= v <= 50, "in [0, 50]")
        require(self, ("occluder_fraction",), lambda v: 0 <= v <= 0.8, "in [0, 0.8]")
        require(self, ("dark_ground",), lambda v: 0 <= v <= 1, "in [0, 1]")
        require(self, ("water", "roofs"), lambda v: isinstance(v, bool), "True or False")


@dataclass(frozen=True, slots=True, eq=False)
class Scene:
    """A ground mosaic in local ENU metres (east x, north y), with what lies on it.

    ``image`` is RGB (not BGR), row 0 the north edge; ``canopy`` is straight (not premultiplied) RGBA to draw over
    the people; ``clutter_xy`` are the (east, north) centres of the clutter painted into ``image``. The arrays are
    read-only: copy them to draw on.
    """

    image: np.ndarray
    canopy: np.ndarray
    clutter_xy: np.ndarray
    west_m: float
    north_m: float
    metres_per_px: float
    walkable_mask: np.ndarray | None = None  # (H, W) bool: ground people can walk on (not water, not roofs)

    def walkable(self, east_north: np.ndarray) -> np.ndarray:
        """(N,) bool: people can stand there (nearest pixel; outside the mosaic: False)."""
        col_row = self.to_pixel(east_north)
        h, w = self.image.shape[:2]
        inside = np.isfinite(col_row).all(axis=-1)
        inside &= (col_row[..., 0] >= 0) & (col_row[..., 0] < w) & (col_row[..., 1] >= 0) & (col_row[..., 1] < h)
        if self.walkable_mask is None:
            return inside
        ok = np.zeros(inside.shape, bool)
        ok[inside] = self.walkable_mask[col_row[inside, 1].astype(np.intp), col_row[inside, 0].astype(np.intp)]
        return ok

    def to_pixel(self, east_north: np.ndarray) -> np.ndarray:
        """(N, 2) east/north metres -> (N, 2) float (col, row); pixel (c, r) spans [c, c + 1) x [r, r + 1)."""
        points = np.asarray(east_north, dtype=np.float64)
        return np.stack([(points[..., 0] - self.west_m) / self.metres_per_px,
                         (self.north_m - points[..., 1]) / self.metres_per_px], axis=-1)

    def occluded(self, east_north: np.ndarray) -> np.ndarray:
        """(N,) bool: canopy alpha >= 128 at the nearest pixel; False outside the mosaic."""
        col_row = self.to_pixel(east_north)
        h, w = self.canopy.shape[:2]
        inside = np.isfinite(col_row).all(axis=-1)
        inside &= (col_row[..., 0] >= 0) & (col_row[..., 0] < w) & (col_row[..., 1] >= 0) & (col_row[..., 1] < h)
        hidden = np.zeros(inside.shape, bool)
        cols, rows = col_row[inside, 0].astype(np.intp), col_row[inside, 1].astype(np.intp)
        hidden[inside] = self.canopy[rows, cols, 3] >= 128
        return hidden

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(west, east, south, north) of the whole mosaic (it may reach a fraction of a pixel past the request)."""
        h, w = self.image.shape[:2]
        mpp = self.metres_per_px
        return (self.west_m, self.west_m + w * mpp, self.north_m - h * mpp, self.north_m)


class _Roof(NamedTuple):
    centre: np.ndarray  # (col, row) pixels
    half: tuple[float, float]  # half length along the ridge, half width (pixels)
    angle: float  # radians, in pixel space
    height_m: float
    colour: tuple[int, int, int]
    gable: bool


def build_scene(config: SceneConfig, west_m: float, south_m: float, east_m: float, north_m: float,
                metres_per_px: float, seed: int) -> Scene:
    """Make a seeded ground mosaic covering [west_m, east_m] x [south_m, north_m] at ``metres_per_px``.

    >>> scene = build_scene(SceneConfig(), 0.0, 0.0, 20.0, 10.0, 0.05, seed=1)
    >>> scene.image.shape, scene.canopy.shape, scene.extent_m
    ((200, 400, 3), (200, 400, 4), (0.0, 20.0, 0.0, 10.0))
    >>> scene.to_pixel(np.array([[0.0, 10.0], [20.0, 0.0]])).tolist()
    [[0.0, 0.0], [400.0, 200.0]]
    """
    bounds = (west_m, south_m, east_m, north_m, metres_per_px)
    if not all(math.isfinite(v) for v in bounds) or east_m <= west_m or north_m <= south_m:
        raise ConfigError("extent", f"need finite west < east and south < north, got {bounds[:4]}")
    if metres_per_px <= 0:
        raise ConfigError("metres_per_px", f"must be > 0, got {metres_per_px}")
    mpp = float(metres_per_px)
    w = max(1, math.ceil((east_m - west_m) / mpp - 1e-6))
    h = max(1, math.ceil((north_m - south_m) / mpp - 1e-6))
    if h * w > MAX_PIXELS:
        raise ConfigError("metres_per_px", f"{w} x {h} px is over {MAX_PIXELS:,} pixels; use a coarser metres_per_px "
                                           f"(at least {mpp * math.sqrt(h * w / MAX_PIXELS):.3g})")
    rng = np.random.default_rng(seed)
    labels, roofs, grid_angle = _layout(config, rng, (h, w), mpp)
    mid = _fractal(rng, (h, w), 0.6 / mpp, 3)
    shadow = np.zeros((h, w), np.uint8)
    for roof in roofs:
        corners = _fill_box(None, roof.centre, roof.half, roof.angle, 0)
        drop = _SHADOW_PX * roof.height_m * SHADOW_PER_HEIGHT / mpp
        hull = cv2.convexHull(np.concatenate([corners, corners + drop]).astype(np.float32))
        cv2.fillPoly(shadow, [np.round((hull - 0.5) * 16).astype(np.int32)], 255, shift=4)
    canopy = _occluders(config, rng, labels, mid, shadow, mpp, grid_angle)
    img = _ground(labels, mid, cv2.GaussianBlur(shadow, (0, 0), max(0.5, 0.1 / mpp)), rng, mpp, grid_angle)
    for roof in roofs:
        _paint_roof(img, roof, mid, mpp, rng)
    clutter_px = _clutter(config, rng, img, labels, canopy, mid, mpp)
    brightness, saturation = 1 - 0.65 * config.dark_ground, 1 - 0.6 * config.dark_ground
    if config.dark_ground > 0:  # the canopy too, so that the scene stays coherent
        grey = np.array([[0.299, 0.587, 0.114]] * 3, np.float32)
        matrix = brightness * (saturation * np.eye(3, dtype=np.float32) + (1 - saturation) * grey)
        # darken the ground's mean, not its detail: texture, clutter and shadows keep their contrast,
        # so dark ground is harder, not quieter, for a detector (a person's own contrast shrinks)
        base = cv2.GaussianBlur(img, (0, 0), max(1.0, 1.0 / mpp))
        img = cv2.transform(base, matrix) + cv2.transform(img - base, matrix / brightness)
        canopy = cv2.transform(canopy, np.pad(matrix, ((0, 1), (0, 1))) + np.diag([0, 0, 0, 1]).astype(np.float32))
    image = cv2.convertScaleAbs(np.maximum(img, 0, out=img))
    clutter_xy = np.column_stack([west_m + clutter_px[:, 0] * mpp, north_m - clutter_px[:, 1] * mpp])
    walkable = (labels != WATER) & (labels != ROOF)
    for array in (image, canopy, clutter_xy, walkable):
        array.flags.writeable = False
    return Scene(image, canopy, clutter_xy, float(west_m), float(north_m), mpp, walkable)


def _noise(rng: np.random.Generator, shape: tuple[int, int], cell_px: float) -> np.ndarray:
    """Value noise, std about 0.5, with features of ``cell_px``; below a pixel, white noise of the averaged spread."""
    h, w = shape
    if cell_px <= 1.0:
        return (rng.random(shape, dtype=np.float32) - np.float32(0.5)) * np.float32(1.73 * cell_px)
    low = rng.random((max(2, round(h / cell_px) + 1), max(2, round(w / cell_px) + 1)), dtype=np.float32)
    return cv2.resize(low * np.float32(2) - np.float32(1), (w, h), interpolation=cv2.INTER_CUBIC)


def _fractal(rng: np.random.Generator, shape: tuple[int, int], cell_px: float, octaves: int) -> np.ndarray:
    """Sum of ``octaves`` noises halving in size and amplitude from ``cell_px``, std about 1; smooth fields are made
    on a coarser grid (finest octave >= 4 cells) and upscaled once."""
    step = max(1.0, cell_px / 2 ** (octaves - 1) / 4)
    small = (max(2, round(shape[0] / step)), max(2, round(shape[1] / step))) if step > 1 else shape
    total = _noise(rng, small, cell_px / step)
    for k in range(1, octaves):
        total += np.float32(0.5**k) * _noise(rng, small, cell_px / step / 2**k)
    total *= np.float32(2 / math.sqrt(sum(0.25**k for k in range(octaves))))
    return total if small == shape else cv2.resize(total, shape[::-1], interpolation=cv2.INTER_LINEAR)


def _fill_box(target: np.ndarray | None, centre: np.ndarray, half: tuple[float, float], angle: float,
              value: int) -> np.ndarray:
    """Fill a rotated rectangle (centre in pixel coordinates, half sizes in pixels) and return its 4 corners."""
    cos, sin = math.cos(angle), math.sin(angle)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32) * np.array(half, np.float32)
    corners = centre + local @ np.array([[cos, sin], [-sin, cos]], np.float32)
    if target is not None:  # cv2 puts pixel centres on integers, we put them on integer + 0.5
        cv2.fillPoly(target, [np.round((corners - 0.5) * 16).astype(np.int32)], value, shift=4)
    return corners


def _layout(config: SceneConfig, rng: np.random.Generator, shape: tuple[int, int],
            mpp: float) -> tuple[np.ndarray, list[_Roof], float]:
    """Material label map: grass, paved plazas, gravel patches, paths, building roofs, water."""
    h, w = shape
    area_m2, diag = h * w * mpp * mpp, math.hypot(h, w)
    grid_angle = rng.uniform(0, math.pi / 2)
    labels = np.full(shape, GRASS, np.uint8)
    target, covered = rng.uniform(0.15, 0.5) * area_m2, 0.0
    while covered < target:
        half = rng.uniform(6, 30, 2)
        _fill_box(labels, rng.uniform((0, 0), (w, h)), tuple(half / mpp), grid_angle, PAVEMENT)
        covered += 4 * half[0] * half[1]
    labels[(_fractal(rng, shape, 16 / mpp, 3) > 1.4) & (labels == GRASS)] = GRAVEL
    for _ in range(1 + rng.poisson(diag * mpp / 120)):
        along = np.array([math.cos(heading := rng.uniform(0, math.pi)), math.sin(heading)])
        t = np.linspace(-1, 1, 97)[:, None]
        sway = rng.normal(0, 0.12) * (1 - t**2) + rng.normal(0, 0.015) * np.sin(3 * np.pi * t + rng.uniform(0, 6.3))
        points = rng.uniform((0, 0), (w, h)) + t * diag * along + diag * sway * np.array([-along[1], along[0]])
        asphalt = rng.random() < 0.4
        width = rng.uniform(3.0, 6.0) if asphalt else rng.uniform(1.5, 4.0)
        cv2.polylines(labels, [np.round((points - 0.5) * 16).astype(np.int32)], False, ASPHALT if asphalt else SAND,
                      thickness=max(1, round(width / mpp)), shift=4)
    roofs: list[_Roof] = []
    placed = np.zeros((rng.poisson(area_m2 / 3500) if config.roofs else 0, 3))  # (col, row, radius) of each roof
    for _ in range(len(placed)):
        half_m, centre = np.sort(rng.uniform(5, 15, 2))[::-1], rng.uniform((0, 0), (w, h))
        angle = grid_angle + rng.choice([0, math.pi / 2]) + rng.normal(0, 0.02)
        colours = _ROOFS[gable := bool(rng.random() < 0.55)]
        roof = _Roof(centre, tuple(half_m / mpp), angle, rng.uniform(5, 14), colours[rng.integers(len(colours))], gable)
        others, radius = placed[:len(roofs)], np.hypot(*roof.half)
        if np.all(np.hypot(*(others[:, :2] - centre).T) > 1.1 * (others[:, 2] + radius)):
            placed[len(roofs)] = (*centre, radius)
            roofs.append(roof)
            _fill_box(labels, centre, tuple((half_m + rng.uniform(1.5, 4)) / mpp), angle, PAVEMENT)
    for roof in roofs:
        _fill_box(labels, roof.centre, roof.half, roof.angle, ROOF)
    if config.water:
        water = np.zeros(shape, np.uint8)
        for _ in range(rng.poisson(min(2.0, area_m2 / 15000))):
            radius = min(rng.uniform(5, 20) / mpp, 0.25 * min(h, w))
            theta = np.linspace(0, 2 * np.pi, 72, endpoint=False)
            wobble = sum(rng.uniform(0, 0.12) * np.cos(k * theta + rng.uniform(0, 6.3)) for k in range(2, 6))
            outline = rng.uniform((0, 0), (w, h)) + radius * (1 + wobble)[:, None] * np.c_[np.cos(theta), np.sin(theta)]
            (c0, r0), (c1, r1) = np.clip(outline.min(0), 0, None).astype(int), outline.max(0).astype(int) + 1
            if not (labels[r0:r1, c0:c1] == ROOF).any():  # no house in the pond
                cv2.fillPoly(water, [np.round((outline - 0.5) * 16).astype(np.int32)], 1, shift=4)
        if rng.random() < 0.25 * min(1.0, diag * mpp / 200):
            _fill_box(water, rng.uniform((0, 0), (w, h)), (diag, rng.uniform(2, 3.5) / mpp), grid_angle, 1)
        labels[(water > 0) & (labels != ROOF)] = WATER
    return labels, roofs, grid_angle


def _line_cover(distance_m: np.ndarray, width_m: float, mpp: float) -> np.ndarray:
    """Share of a pixel covered by a line of ``width_m`` whose centre is ``distance_m`` from the pixel centre."""
    return np.clip(np.minimum(distance_m + mpp / 2, width_m / 2) - np.maximum(distance_m - mpp / 2, -width_m / 2),
                   0, None) / np.float32(mpp)


def _rotated_tile(tile: np.ndarray, angle: float, shape: tuple[int, int]) -> np.ndarray:
    """Repeat a periodic ``tile`` (rows along v, columns along u, in pixels) over the mosaic, turned by ``angle``."""
    (h, w), (th, tw) = shape, tile.shape
    cos, sin = math.cos(angle), math.sin(angle)
    xs, ys = np.array([0, w, 0, w]), np.array([0, 0, h, h])
    u, v = xs * cos + ys * sin, ys * cos - xs * sin
    u0, v0 = math.floor(u.min() / tw) * tw, math.floor(v.min() / th) * th if th > 1 else 0  # 1 row: a 1-D pattern
    source = np.tile(tile, (math.ceil((v.max() - v0) / th) + 1 if th > 1 else 1, math.ceil((u.max() - u0) / tw) + 1))
    matrix = np.array([[cos, sin, -u0], [-sin, cos, -v0]], np.float32)
    return cv2.warpAffine(source, matrix, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def _slabs(rng: np.random.Generator, mpp: float) -> np.ndarray:
    """Periodic tile of paving-slab brightness: 12 x 12 slabs of 0.35-0.6 m (or 2:1, in running bond), 12 mm joints."""
    width = rng.uniform(0.35, 0.6)
    length = width * rng.choice([1.0, 1.0, 2.0])
    tile_w, tile_h = max(12, round(12 * length / mpp)), max(12, round(12 * width / mpp))
    slab_u, slab_v = tile_w / 12, tile_h / 12
    fv = (np.arange(tile_h, dtype=np.float32)[:, None] + 0.5) / np.float32(slab_v)
    row = np.floor(fv)
    fu = (np.arange(tile_w, dtype=np.float32)[None, :] + 0.5) / np.float32(slab_u) + 0.5 * (row % 2)
    col = np.floor(fu)
    joint = np.maximum(_line_cover(np.minimum(fu - col, 1 + col - fu) * np.float32(slab_u * mpp), 0.012, mpp),
                       _line_cover(np.minimum(fv - row, 1 + row - fv) * np.float32(slab_v * mpp), 0.012, mpp))
    shade = rng.uniform(0.94, 1.06, (12, 12)).astype(np.float32)[row.astype(int) % 12, col.astype(int) % 12]
    return shade * (1 - 0.45 * np.minimum(joint, 1))


def _ground(labels: np.ndarray, mid: np.ndarray, shadow: np.ndarray, rng: np.random.Generator, mpp: float,
            grid_angle: float) -> np.ndarray:
    """Float RGB ground of the label map with the blurred ``shadow`` (uint8, 255 = full shadow) applied."""
    shape = labels.shape

    def per_label(values: list[float]) -> np.ndarray:
        return cv2.LUT(labels, np.pad(np.array(values, np.float32), (0, 256 - len(values))))

    dry = _fractal(rng, shape, 30 / mpp, 2)
    gain = per_label(_PATCHES) * _fractal(rng, shape, 8 / mpp, 3)
    gain += 1
    shade = cv2.LUT(shadow, np.linspace(0, 1, 256, dtype=np.float32))
    gain *= 1 - (1 - SHADOW_GAIN) * shade
    pattern = _rotated_tile(_slabs(rng, mpp), grid_angle, shape)
    np.copyto(pattern, 1, where=labels != PAVEMENT)
    gain *= pattern
    period = max(2, round(2 * rng.uniform(1.5, 3.0) / mpp))  # mowing stripes on the lawns (the less dry grass)
    stripes = np.clip(3 * np.sin(np.arange(period, dtype=np.float32) * np.float32(2 * math.pi / period)), -1, 1)
    pattern = _rotated_tile(1 + 0.05 * stripes[None, :], grid_angle + rng.choice([0, math.pi / 2]), shape)
    np.copyto(pattern, 1, where=(labels != GRASS) | (dry > 0.3))
    gain *= pattern
    extra = per_label(_MID) * mid
    extra += per_label(_GRAIN) * _noise(rng, shape, 0.03 / mpp)
    dry = per_label(_DRY) * dry
    planes = []
    for channel, (tint, blue_cast) in enumerate(zip(_DRY_TINT, (0, 1, 6), strict=True)):
        plane = per_label([colour[channel] for colour in _PALETTE])
        plane *= gain
        plane += extra
        cv2.scaleAdd(dry, tint, plane, dst=plane)
        if blue_cast:
            cv2.scaleAdd(shade, float(blue_cast), plane, dst=plane)
        planes.append(plane)
    img = cv2.merge(planes)
    rows, cols = np.nonzero(labels == WATER)
    if rows.size:  # water: darker with depth, a muddy margin at the shore, faint wind ripples
        depth = cv2.distanceTransform((labels == WATER).view(np.uint8), cv2.DIST_L2, 3)[rows, cols] * np.float32(mpp)
        heading, wavelength = rng.uniform(0, math.pi), rng.uniform(0.4, 0.9)
        along = (cols * math.cos(heading) + rows * math.sin(heading)).astype(np.float32)
        ripples = np.sin(along * np.float32(2 * math.pi * mpp / wavelength) + 2 * mid[rows, cols])
        shore = np.exp(-depth / np.float32(0.3))[:, None]
        colour = img[rows, cols] * (0.72 + 0.28 * np.exp(-depth / np.float32(3)))[:, None] + 2.5 * ripples[:, None]
        img[rows, cols] = colour * (1 - shore) + np.array([104, 100, 78], np.float32) * shore
    return img


def _window(shape: tuple[int, ...], centre: np.ndarray, reach: float,
            extra: np.ndarray | None = None) -> tuple[tuple[slice, slice], np.ndarray, np.ndarray]:
    """Slices of the pixels within ``reach`` of ``centre`` (a point on the image) and of ``centre + extra``, and the
    centre-relative offsets (dx, dy) of their pixel centres (a row and a column, to broadcast)."""
    ends = np.stack([centre, centre + (0 if extra is None else extra)])
    (c0, r0), (c1, r1) = np.maximum(0, (ends.min(0) - reach).astype(int)), (ends.max(0) + reach).astype(int) + 1
    c1, r1 = min(shape[1], c1), min(shape[0], r1)
    dx = np.arange(c0, c1, dtype=np.float32)[None, :] + np.float32(0.5 - centre[0])
    dy = np.arange(r0, r1, dtype=np.float32)[:, None] + np.float32(0.5 - centre[1])
    return (slice(r0, r1), slice(c0, c1)), dx, dy


def _blob_alpha(rng: np.random.Generator, dx: np.ndarray, dy: np.ndarray, radius: float, wobble: float, soft: float,
                ragged: np.ndarray | float = 0.0) -> np.ndarray:
    """Soft-edged alpha of a roundish blob whose outline radius wobbles by up to ``wobble`` (relative) in each of
    4 random lobe patterns, plus ``ragged`` pixels."""
    theta = np.arctan2(dy, dx)
    rim = np.float32(radius) + ragged
    for k, amplitude, phase in zip(range(2, 6), rng.uniform(0, wobble, 4), rng.uniform(0, 2 * math.pi, 4), strict=True):
        rim = rim + np.float32(radius * amplitude) * np.cos(np.float32(k) * theta + np.float32(phase))
    return np.clip((rim - np.sqrt(dx * dx + dy * dy)) / np.float32(soft) + np.float32(0.5), 0, 1)


def _cast(shadow: np.ndarray, where: tuple[slice, slice], alpha: np.ndarray, drop: np.ndarray) -> None:
    """Add the shadow of an object of footprint ``alpha`` (at ``where``), moved by ``drop`` pixels, to ``shadow``."""
    (rows, cols), (dc, dr) = where, np.round(drop).astype(int)
    r0, c0 = max(0, rows.start + dr), max(0, cols.start + dc)
    r1, c1 = min(shadow.shape[0], rows.stop + dr), min(shadow.shape[1], cols.stop + dc)
    if r0 < r1 and c0 < c1:
        patch = alpha[r0 - rows.start - dr:r1 - rows.start - dr, c0 - cols.start - dc:c1 - cols.start - dc]
        np.maximum(shadow[r0:r1, c0:c1], (255 * patch).astype(np.uint8), out=shadow[r0:r1, c0:c1])


def _composite(canopy: np.ndarray, where: tuple[slice, slice], rgb: np.ndarray, alpha: np.ndarray) -> int:
    """Draw straight RGBA over ``canopy[where]``; return how many pixels became occluded (alpha >= 128)."""
    if not canopy[where][..., 3].any():
        canopy[where] = np.clip(np.dstack([rgb, alpha * 255]) + 0.5, 0, 255).astype(np.uint8)
        return int(np.count_nonzero(alpha >= 0.5))
    below = canopy[where].astype(np.float32)
    a_below = below[..., 3] / 255
    a_out = alpha + a_below * (1 - alpha)
    weight = (a_below * (1 - alpha) / np.maximum(a_out, 1e-6))[..., None]
    colour = rgb * (1 - weight) + below[..., :3] * weight
    canopy[where] = np.clip(np.dstack([colour, a_out * 255]) + 0.5, 0, 255).astype(np.uint8)
    return int(np.count_nonzero((a_out >= 0.5) & (a_below < 0.5)))


def _occluders(config: SceneConfig, rng: np.random.Generator, labels: np.ndarray, mid: np.ndarray,
               shadow: np.ndarray, mpp: float, grid_angle: float) -> np.ndarray:
    """RGBA canopy of trees (in groups, rows and alone) and awnings (on pavement) covering about
    ``occluder_fraction`` of the mosaic; their ground shadows go into ``shadow``."""
    h, w = labels.shape
    canopy = np.zeros((h, w, 4), np.uint8)
    target, covered, previous = config.occluder_fraction * h * w, 0, None
    for _ in range(round(1000 + 10 * target / (50 / mpp**2)) if target > 0 else 0):  # 10 x the trees it takes
        if covered >= target:
            break
        awning = rng.random() < 0.15  # on pavement; a tree is often next to the previous one (groups and rows)
        size = rng.uniform(1.5, 4.0, 2) / mpp if awning else rng.uniform(2.0, 6.0) / mpp  # half sizes or radius
        centre = rng.uniform((0, 0), (w, h))
        if not awning and previous is not None and rng.random() < 0.6:
            heading = rng.uniform(0, 2 * math.pi)
            centre = previous[0] + (previous[1] + size) * rng.uniform(0.6, 1.0) * np.array([math.cos(heading),
                                                                                            math.sin(heading)])
        footprint = min(h * w, 4 * size[0] * size[1] if awning else math.pi * size**2)
        previous = None
        if not (0 <= centre[0] < w and 0 <= centre[1] < h) or covered + footprint > 1.3 * target:
            continue
        if awning and labels[int(centre[1]), int(centre[0])] == PAVEMENT:
            covered += _awning(canopy, shadow, rng, centre, tuple(size), mpp, grid_angle)
        elif not awning and labels[int(centre[1]), int(centre[0])] < WATER:
            covered += _tree(canopy, shadow, rng, centre, size, mid, mpp)
            previous = (centre, size)
    return canopy


def _tree(canopy: np.ndarray, shadow: np.ndarray, rng: np.random.Generator, centre: np.ndarray, radius: float,
          mid: np.ndarray, mpp: float) -> int:
    """Paint one tree crown (dome-shaded leaf clumps, soft ragged rim) and its shadow; return newly occluded pixels."""
    where, dx, dy = _window(canopy.shape, centre, radius * 1.4)
    clumps = mid[where]
    alpha = _blob_alpha(rng, dx, dy, radius, 0.08, max(1.0, 0.3 / mpp), np.float32(0.1 * radius) * clumps)
    _cast(shadow, where, alpha, _SHADOW_PX * (radius * mpp * rng.uniform(1.0, 1.6) + 2) * SHADOW_PER_HEIGHT / mpp)
    lit = np.clip((dx * _SHADOW_PX[0] + dy * _SHADOW_PX[1]) / np.float32(-radius), -1, 1)
    dome = np.sqrt(np.clip(1 - (dx * dx + dy * dy) / np.float32(radius * radius), 0, 1))
    shade = 0.72 + 0.22 * lit + 0.15 * dome + 0.18 * clumps + 0.3 * _noise(rng, alpha.shape, 0.12 / mpp)  # leaves
    green = np.array(_TREE_GREENS[rng.integers(len(_TREE_GREENS) - 1) if rng.random() > 0.04 else -1], np.float32)
    return _composite(canopy, where, green * (shade * np.float32(rng.uniform(0.85, 1.15)))[..., None], alpha)


def _box_coords(dx: np.ndarray, dy: np.ndarray, half: tuple[float, float], angle: float):
    """(alpha, u, v) of a rotated rectangle: 1-px antialiased inside mask, and coordinates along/across ``angle``."""
    cos, sin = np.float32(math.cos(angle)), np.float32(math.sin(angle))
    u, v = dx * cos + dy * sin, dy * cos - dx * sin
    return np.clip(half[0] - np.abs(u) + 0.5, 0, 1) * np.clip(half[1] - np.abs(v) + 0.5, 0, 1), u, v


def _awning(canopy: np.ndarray, shadow: np.ndarray, rng: np.random.Generator, centre: np.ndarray,
            half: tuple[float, float], mpp: float, grid_angle: float) -> int:
    """Paint a plain or striped awning (sloping toward its front) and its shadow; return newly occluded pixels."""
    where, dx, dy = _window(canopy.shape, centre, float(np.hypot(*half)) + 1)
    alpha, u, v = _box_coords(dx, dy, half, grid_angle + rng.choice([0, math.pi / 2]))
    _cast(shadow, where, alpha, _SHADOW_PX * 3.0 * SHADOW_PER_HEIGHT / mpp)
    first, second = rng.choice(len(_AWNINGS), 2, replace=False)
    colour = np.full(u.shape + (3,), _AWNINGS[first], np.float32)
    if rng.random() < 0.6:
        colour[np.floor(u * np.float32(mpp / rng.uniform(0.3, 0.7))) % 2 == 1] = _AWNINGS[second]
    colour *= (0.86 + 0.12 * v / np.float32(half[1]))[..., None]
    return _composite(canopy, where, colour, alpha)


def _paint_roof(img: np.ndarray, roof: _Roof, mid: np.ndarray, mpp: float, rng: np.random.Generator) -> None:
    """Paint a gable roof (two shaded slopes, ridge, tile courses) or a flat one (parapet, a few plant boxes)."""
    where, dx, dy = _window(img.shape, roof.centre, float(np.hypot(*roof.half)) + 1)
    inside, u, v = _box_coords(dx, dy, roof.half, roof.angle)
    if roof.gable:
        facing = float(_SHADOW_PX @ np.array([-math.sin(roof.angle), math.cos(roof.angle)]))  # the +v slope's shade
        shade = 0.93 - 0.15 * np.sign(v) * facing
        shade *= 0.97 + 0.03 * np.sin(np.abs(v) * np.float32(2 * math.pi * mpp / 0.3))
        shade += 0.14 * _line_cover(np.abs(v) * np.float32(mpp), 0.2, mpp)
    else:
        edge = np.minimum(roof.half[0] - np.abs(u), roof.half[1] - np.abs(v)) * np.float32(mpp)
        shade = 1 + 0.12 * (edge < 0.35) - 0.1 * _line_cover(edge - 0.4, 0.08, mpp)
        for _ in range(rng.integers(0, 4)):
            box = rng.uniform(-0.6, 0.6, 2) * roof.half
            size = rng.uniform(0.6, 1.5, 2) / mpp
            shade = np.where((np.abs(u - box[0]) < size[0]) & (np.abs(v - box[1]) < size[1]), 1.2, shade)
    colour = np.array(roof.colour, np.float32) * (shade + 0.03 * mid[where])[..., None]
    img[where] += (colour - img[where]) * inside[..., None]


def _clutter(config: SceneConfig, rng: np.random.Generator, img: np.ndarray, labels: np.ndarray,
             canopy: np.ndarray, mid: np.ndarray, mpp: float) -> np.ndarray:
    """Paint head-like clutter (bins, bollards, bushes, stains) on open ground; return their (col, row) centres."""
    h, w = labels.shape
    wanted = round(config.clutter_per_100m2 * h * w * mpp * mpp / 100)
    found = [np.zeros((0, 2))]
    for _ in range(8 if wanted else 0):  # open ground: not water, roof or under the canopy
        candidates = rng.uniform((0, 0), (w, h), size=(4 * wanted + 16, 2))
        cols, rows = candidates[:, 0].astype(np.intp), candidates[:, 1].astype(np.intp)
        found.append(candidates[(labels[rows, cols] < WATER) & (canopy[rows, cols, 3] < 128)])
        if sum(len(f) for f in found) >= wanted:
            break
    centres = np.concatenate(found)[:wanted]
    soft = max(1.0, 0.04 / mpp)
    for centre, kind in zip(centres, rng.choice(len(_CLUTTER), len(centres), p=[c[0] for c in _CLUTTER]), strict=True):
        _, (low, high), height, colours, wobble, stain = _CLUTTER[kind]
        radius = rng.uniform(low, high) / 2 / mpp
        drop = _SHADOW_PX * height * SHADOW_PER_HEIGHT / mpp
        where, dx, dy = _window(img.shape, centre, radius + 2 * soft, drop)
        alpha = _blob_alpha(rng, dx, dy, radius, wobble, soft)
        colour = np.array(colours[rng.integers(len(colours))], np.float32) * np.float32(rng.uniform(0.9, 1.1))
        if stain:
            img[where] *= 1 - (1 - colour) * alpha[..., None]
            continue
        length = float(np.hypot(*drop))  # the shadow of an upright object: its disc swept along the shadow
        t = np.clip((dx * _SHADOW_PX[0] + dy * _SHADOW_PX[1]), 0, length)
        swept = np.clip((radius - np.hypot(dx - t * _SHADOW_PX[0], dy - t * _SHADOW_PX[1])) / soft + 0.5, 0, 1)
        img[where] *= 1 - 0.42 * (swept * (1 - alpha))[..., None]
        dome = np.sqrt(np.clip(1 - (dx * dx + dy * dy) / np.float32(radius * radius), 0, 1))
        lit = np.clip((dx * _SHADOW_PX[0] + dy * _SHADOW_PX[1]) / np.float32(-radius), -1, 1)
        shade = 0.8 + 0.25 * dome + 0.12 * lit + (0.15 * mid[where] if wobble else 0)
        if kind == 0:  # a bin's lid: flat, with a lighter rim
            shade = 1.0 + 0.35 * np.clip(1 - np.abs(np.hypot(dx, dy) - 0.85 * radius) / (0.12 * radius + 1), 0, 1)
        img[where] += (colour * shade[..., None] - img[where]) * alpha[..., None]
    return centres + 0.0
