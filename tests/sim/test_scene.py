"""The procedural ground scene: seeded, in metres, and its knobs do what they say."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.sim.scene import Scene, SceneConfig, build_scene

WEST, SOUTH, EAST, NORTH, MPP = 100.0, 200.0, 160.0, 240.0, 0.05  # 60 x 40 m: 1200 x 800 px


@cache
def _scene(seed: int = 0, **config: float) -> Scene:
    return build_scene(SceneConfig(**config), WEST, SOUTH, EAST, NORTH, MPP, seed)


def _brightness(image: np.ndarray) -> float:
    return float(image.astype(np.float64).mean())


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    a, b = _scene(4), build_scene(SceneConfig(), WEST, SOUTH, EAST, NORTH, MPP, 4)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.canopy, b.canopy)
    np.testing.assert_array_equal(a.clutter_xy, b.clutter_xy)
    other = _scene(5)
    assert np.mean(a.image != other.image) > 0.5


def test_shape_extent_and_pixel_convention() -> None:
    scene = _scene()
    assert scene.image.shape == (800, 1200, 3) and scene.image.dtype == np.uint8
    assert scene.canopy.shape == (800, 1200, 4) and scene.canopy.dtype == np.uint8
    assert scene.extent_m == pytest.approx((WEST, EAST, SOUTH, NORTH))
    corners = np.array([[WEST, NORTH], [EAST, SOUTH], [WEST + MPP / 2, NORTH - 3.5 * MPP]])
    np.testing.assert_allclose(scene.to_pixel(corners), [[0, 0], [1200, 800], [0.5, 3.5]], atol=1e-9)
    assert not scene.image.flags.writeable and not scene.canopy.flags.writeable


def test_a_request_between_pixels_is_covered() -> None:
    scene = build_scene(SceneConfig(), 0.0, 0.0, 1.01, 0.5, 0.1, seed=0)
    assert scene.image.shape[:2] == (5, 11)
    west, east, south, north = scene.extent_m
    assert west == 0.0 and north == 0.5 and east >= 1.01 and south == pytest.approx(0.0)


def test_clutter_count_place_and_paint() -> None:
    scene, bare = _scene(2, clutter_per_100m2=2.0), _scene(2, clutter_per_100m2=0.0)
    expected = 2.0 * (EAST - WEST) * (NORTH - SOUTH) / 100
    assert 0.9 * expected <= len(scene.clutter_xy) <= expected and len(bare.clutter_xy) == 0
    east, north = scene.clutter_xy.T
    assert np.all((east > WEST) & (east < EAST) & (north > SOUTH) & (north < NORTH))
    assert not scene.occluded(scene.clutter_xy).any()
    cols, rows = scene.to_pixel(scene.clutter_xy).astype(int).T
    centre = scene.image[rows, cols].astype(float)
    assert np.all(np.abs(centre - bare.image[rows, cols]).sum(axis=1) > 10)  # painted; the rest is unchanged
    ring = np.stack([bare.image[np.clip(rows + dr, 0, 799), np.clip(cols + dc, 0, 1199)].astype(float)
                     for dr, dc in [(-20, 0), (20, 0), (0, -20), (0, 20)]])  # 1 m away
    assert np.mean(np.abs(centre - np.median(ring, axis=0)).sum(axis=1) > 30) > 0.8


def test_occluded_inside_canopy_not_in_the_open_or_outside() -> None:
    scene = _scene(1, occluder_fraction=0.2)
    alpha = scene.canopy[..., 3]
    assert 0.12 < np.mean(alpha >= 128) < 0.3
    (r_in, c_in), (r_out, c_out) = np.argwhere(alpha == 255)[0], np.argwhere(alpha == 0)[0]
    cells = np.array([[c_in + 0.5, r_in + 0.5], [c_out + 0.5, r_out + 0.5]])
    points = np.column_stack([WEST + cells[:, 0] * MPP, NORTH - cells[:, 1] * MPP])
    outside = np.array([[WEST - 1, NORTH - 1], [EAST + 1, NORTH - 1], [WEST + 1, NORTH + 0.01], [math.nan, 0]])
    assert scene.occluded(points).tolist() == [True, False]
    assert not scene.occluded(outside).any()
    assert scene.occluded(np.zeros((0, 2))).shape == (0,)


def test_no_occluders_no_canopy() -> None:
    scene = _scene(1, occluder_fraction=0.0)
    assert not scene.canopy.any()
    assert not scene.occluded(np.column_stack([np.linspace(WEST, EAST, 50), np.linspace(SOUTH, NORTH, 50)])).any()


def test_dark_ground_darkens_and_desaturates() -> None:
    normal, dark = _scene(3), _scene(3, dark_ground=1.0)
    assert _brightness(dark.image) < 0.45 * _brightness(normal.image)
    spread = [float(np.mean(np.ptp(s.image.astype(float), axis=2))) for s in (normal, dark)]
    assert spread[1] < 0.25 * spread[0]
    np.testing.assert_array_equal(dark.canopy[..., 3], normal.canopy[..., 3])  # the same scene, only darker
    assert _brightness(dark.canopy[..., :3]) < 0.45 * _brightness(normal.canopy[..., :3])


def test_water_and_roofs_can_be_left_out() -> None:
    scene = build_scene(SceneConfig(water=False, roofs=False), 0.0, 0.0, 200.0, 150.0, 0.25, seed=7)
    r, g, b = np.moveaxis(scene.image.astype(int), 2, 0)
    assert np.mean((b > r + 15) & (g > r + 15)) < 0.001  # no blue-green water


@pytest.mark.parametrize("field, value", [("clutter_per_100m2", -1.0), ("occluder_fraction", 0.95),
                                          ("dark_ground", 1.5), ("dark_ground", math.nan), ("water", "yes")])
def test_bad_config_is_refused(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        SceneConfig(**{field: value})


@pytest.mark.parametrize("bounds, field", [((10, 0, 10, 5, 0.05), "extent"), ((0, 5, 10, 5, 0.05), "extent"),
                                           ((0, 0, math.inf, 5, 0.05), "extent"), ((0, 0, 10, 5, 0.0), "metres_per_px"),
                                           ((0, 0, 1000, 1000, 0.01), "metres_per_px")])
def test_bad_extent_is_refused(bounds: tuple[float, ...], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        build_scene(SceneConfig(), *bounds, seed=0)
