"""Camera motion compensation: known warps recovered, failures flagged, a simulated flight followed."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.geo.camera import plane_homography
from crowdtrack.sim.clip import plan
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer
from crowdtrack.track.cmc import AUTHORS_CMC, CameraMotionEstimator, CmcConfig, full_size_warp
from crowdtrack.track.kalman import warp as warp_states


def _texture(height: int, width: int, seed: int = 0) -> np.ndarray:
    """Ground-like texture: blurred noise at two scales, RGB uint8."""
    rng = np.random.default_rng(seed)
    fine = cv2.GaussianBlur(rng.normal(0, 1, (height, width)), (0, 0), 2.0)
    coarse = cv2.GaussianBlur(rng.normal(0, 1, (height, width)), (0, 0), 12.0)
    grey = fine / fine.std() * 30 + coarse / coarse.std() * 40 + 128
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def _similarity(angle_deg: float, scale: float, shift: tuple[float, float], centre: tuple[float, float]) -> np.ndarray:
    """OpenCV 2 x 3 similarity about ``centre`` (OpenCV pixel coordinates), then ``shift``."""
    m = cv2.getRotationMatrix2D(centre, angle_deg, scale)
    m[:, 2] += shift
    return m


def _grid(width: int, height: int, margin: float = 0.2) -> np.ndarray:
    xs, ys = np.meshgrid(np.linspace(margin * width, (1 - margin) * width, 7),
                         np.linspace(margin * height, (1 - margin) * height, 5))
    return np.column_stack([xs.ravel(), ys.ravel()])


def _apply(warp: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return xy @ warp[:, :2].T + warp[:, 2]


def _opencv_map_in_our_pixels(m: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Where OpenCV's warp ``m`` (integer-centred pixels) moves crowdtrack's points ``xy`` (centres at i + 1/2)."""
    return _apply(m, xy - 0.5) + 0.5


@pytest.mark.parametrize("downscale", [1.0, 2.0, 4.0])
@pytest.mark.parametrize(("angle", "scale", "shift"), [(0.0, 1.0, (6.0, -4.0)), (1.5, 1.0, (3.0, 2.0)),
                                                       (-0.8, 1.02, (-5.0, 7.0)), (0.3, 0.985, (0.0, 0.0))])
def test_known_similarities_are_recovered_to_a_fraction_of_a_pixel(downscale: float, angle: float, scale: float,
                                                                    shift: tuple[float, float]) -> None:
    height, width = 540, 960
    image = _texture(height, width)
    m = _similarity(angle, scale, shift, (width / 2 - 17.0, height / 2 + 9.0))
    moved = cv2.warpAffine(image, m, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    cmc = CameraMotionEstimator(CmcConfig(downscale=downscale))
    assert not cmc.update(image).ok  # no previous frame: identity, flagged
    motion = cmc.update(moved)
    assert motion.ok and motion.inliers >= 50
    grid = _grid(width, height)
    error = np.hypot(*(_apply(motion.warp, grid) - _opencv_map_in_our_pixels(m, grid)).T)
    assert error.max() < 0.25 * downscale, error.max()
    assert motion.scale == pytest.approx(scale, abs=2e-3)
    assert motion.rotation_deg == pytest.approx(-angle, abs=0.05)  # OpenCV's positive angle turns y-down images


@pytest.mark.parametrize("config", [CmcConfig(), AUTHORS_CMC], ids=["crowdtrack", "authors"])
def test_a_drifting_camera_is_followed_frame_after_frame(config: CmcConfig) -> None:
    """Twenty frames of random small moves: corners followed from frame to frame (and found again when
    they leave the image) give every frame's motion, as fresh corners every frame do."""
    rng = np.random.default_rng(5)
    height, width = 540, 960
    base = _texture(height + 300, width + 300, seed=3)
    total = np.array([[1.0, 0, -150], [0, 1, -150], [0, 0, 1]])
    cmc = CameraMotionEstimator(config)
    grid = _grid(width, height)
    for f in range(20):
        step = _similarity(rng.uniform(-1, 1), 1 + rng.uniform(-0.01, 0.01), tuple(rng.uniform(-10, 10, 2)),
                           (width / 2, height / 2))
        if f:
            total = np.vstack([step, [0, 0, 1]]) @ total
        frame = cv2.warpAffine(base, total[:2], (width, height), borderMode=cv2.BORDER_REFLECT)
        motion = cmc.update(frame)
        if f:
            assert motion.ok
            error = np.hypot(*(_apply(motion.warp, grid) - _opencv_map_in_our_pixels(step, grid)).T).max()
            assert error < 0.3, (f, error)


def test_a_warp_of_the_small_image_becomes_one_of_the_full_image() -> None:
    """``full_size_warp`` against the definition: shrink, warp, grow, in both pixel conventions."""
    small = _similarity(2.0, 1.01, (1.5, -0.5), (40.0, 30.0))
    full = full_size_warp(small, 4.0)
    p = np.array([[0.0, 0.0], [123.4, 56.7], [960.0, 540.0]])  # crowdtrack pixels, full size
    q = p / 4.0 - 0.5  # OpenCV's pixels of the small image
    expected = (_apply(small, q) + 0.5) * 4.0
    assert np.allclose(_apply(full, p), expected, atol=1e-9)


def test_too_few_corners_is_a_failure_and_the_identity() -> None:
    blank = np.full((240, 320, 3), 90, np.uint8)
    cmc = CameraMotionEstimator(CmcConfig(downscale=1))
    cmc.update(blank)
    motion = cmc.update(blank)
    assert not motion.ok
    assert np.array_equal(motion.warp, np.eye(2, 3))


def test_an_unrelated_frame_is_a_failure() -> None:
    cmc = CameraMotionEstimator(CmcConfig(downscale=1))
    cmc.update(_texture(240, 320, seed=1))
    motion = cmc.update(_texture(240, 320, seed=2))
    assert not motion.ok or motion.inliers < 0.2 * motion.tracked
    if not motion.ok:
        assert np.array_equal(motion.warp, np.eye(2, 3))


def test_corners_around_excluded_points_are_not_used() -> None:
    """Excluding the whole image leaves no corner, so the next fit fails."""
    image = _texture(240, 320)
    everywhere = _grid(320, 240, margin=0.0)
    dense = np.stack(np.meshgrid(np.arange(0, 320, 8.0), np.arange(0, 240, 8.0)), axis=-1).reshape(-1, 2)
    cmc = CameraMotionEstimator(CmcConfig(downscale=1, exclude_radius_px=8))
    cmc.update(image, exclude=dense)
    assert not cmc.update(image).ok
    cmc.reset()
    cmc.update(image, exclude=everywhere)  # a few discs: plenty of corners left
    assert cmc.update(image).ok


def test_moving_people_excluded_do_not_pull_the_estimate() -> None:
    """A static scene under many bright blobs sliding 6 px right: RANSAC alone follows the blobs, their
    corners excluded the camera is seen not to move."""
    image = _texture(300, 400)
    blobs = np.stack(np.meshgrid(np.arange(30, 380, 35.0), np.arange(30, 280, 35.0)), axis=-1).reshape(-1, 2)
    frames = []
    for dx in (0.0, 6.0):
        frame = image.copy()
        for x, y in blobs + (dx, 0.0):  # test scene only: a few dozen drawn blobs
            cv2.circle(frame, (int(x), int(y)), 5, (255, 255, 255), -1)
        frames.append(frame)
    shifts = {}
    for exclude in (None, blobs + 0.5):
        # corners packed densely (the authors' spacing), so that the blobs' strong corners are many
        cmc = CameraMotionEstimator(CmcConfig(downscale=1, max_corners=1000, min_distance_px=1, exclude_radius_px=20))
        cmc.update(frames[0], exclude=exclude)
        motion = cmc.update(frames[1])
        assert motion.ok
        shifts[exclude is None] = np.abs(motion.warp - np.eye(2, 3)).max()
    assert shifts[True] > 3.0  # the blobs' motion taken for the camera's
    assert shifts[False] < 0.05


def test_bad_images_and_settings_are_refused() -> None:
    cmc = CameraMotionEstimator()
    with pytest.raises(ValueError, match="uint8"):
        cmc.update(np.zeros((10, 10, 3)))
    with pytest.raises(ValueError, match="uint8"):
        cmc.update(np.zeros((10, 10, 4), np.uint8))
    cmc.update(np.zeros((20, 30), np.uint8))
    with pytest.raises(ValueError, match="frame size changed"):
        cmc.update(np.zeros((21, 30), np.uint8))
    with pytest.raises(ConfigError, match="max_scale_change"):
        CmcConfig(max_scale_change=1.0)
    with pytest.raises(ConfigError, match="min_inliers"):
        CmcConfig(min_inliers=2)


def test_paper_downscale_factors() -> None:
    assert CmcConfig().factor_for(1920) == 2.0
    assert CmcConfig().factor_for(3840) == 4.0
    assert CmcConfig(downscale=3).factor_for(3840) == 3.0


def test_a_simulated_moving_drone_is_followed() -> None:
    """On rendered frames of a turning, moving flight the estimate maps the ground as the true camera does.

    The truth is the ground plane's homography between consecutive poses at head height (what the
    tracker's points lie on); at nadir it is a similarity up to the flight's small tilts.
    """
    config, base = load_preset("tiny")
    flight, crowd, scene = plan(config, 11, base)
    intr = config.camera.intrinsics
    renderer = Renderer(scene, intr, config.look, config.imaging, seed=11)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(11))
    cmc = CameraMotionEstimator(CmcConfig(downscale=1))
    grid = _grid(intr.width, intr.height)
    errors, moved = [], []
    for f in range(0, 24):
        here = crowd.present[f]
        ids = crowd.ids[f][here]
        image, heads, _, _ = renderer.render(flight.at(f), crowd.xy[f][here], crowd.heading[f][here],
                                             crowd.moving[f][here],
                                             Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids]), f,
                                             flight.at(f - 1) if f else None)
        motion = cmc.update(image, exclude=heads)
        if f == 0:
            continue
        assert motion.ok
        h = plane_homography(intr, flight.at(f), 1.7) @ np.linalg.inv(plane_homography(intr, flight.at(f - 1), 1.7))
        truth = np.column_stack([grid, np.ones(len(grid))]) @ h.T
        truth = truth[:, :2] / truth[:, 2:]
        errors.append(np.hypot(*(_apply(motion.warp, grid) - truth).T).max())
        moved.append(np.hypot(*(truth - grid).T).max())
    assert sum(moved) > 15.0  # the camera does move (and turn): about 0.8 px a frame here
    assert np.median(errors) < 0.5 and max(errors) < 1.5, errors


def test_the_warp_moves_the_tracks_states_with_the_ground() -> None:
    """Position takes the whole warp, velocity its linear part (``kalman.warp``), on a CMC estimate."""
    image = _texture(240, 320)
    m = _similarity(3.0, 1.0, (4.0, 1.0), (160.0, 120.0))
    moved = cv2.warpAffine(image, m, (320, 240), borderMode=cv2.BORDER_REFLECT)
    cmc = CameraMotionEstimator(CmcConfig(downscale=1))
    cmc.update(image)
    motion = cmc.update(moved)
    mean = np.array([[100.0, 80.0, 1.0, 0.0]])
    out, _ = warp_states(mean, np.ones((1, 3)), motion.warp)
    assert np.allclose(out[0, :2], _opencv_map_in_our_pixels(m, mean[:, :2])[0], atol=0.1)
    a = math.radians(-3.0)  # the image turns by -3 degrees (y down), so does a velocity
    assert np.allclose(out[0, 2:], [math.cos(a), math.sin(a)], atol=0.01)
