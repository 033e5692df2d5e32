"""The localiser's input scale: people's size from altitude and camera, the scale chosen from it, and
points mapped back to the frame's pixels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError
from crowdtrack.localise.scale import MIN_PERSON_PX, SCALE_STEP, ScaledLocaliser, input_scale, smallest_person_px


def test_a_person_straight_below_is_focal_times_width_over_distance() -> None:
    assert smallest_person_px(1000.0, 47.7, -90.0, 0.0) == pytest.approx(1000.0 * 0.46 / 46.0)


def test_a_tilted_camera_sees_its_smallest_person_at_the_top_edge() -> None:
    nadir = smallest_person_px(1400.0, 100.0, -90.0, 40.0)
    tilted = smallest_person_px(1400.0, 100.0, -60.0, 40.0)
    # the top edge's ray is 40 degrees below the horizon: sin(40) of the nadir size at the same altitude
    assert tilted == pytest.approx(1400.0 * 0.46 * math.sin(math.radians(40.0)) / 98.3)
    assert tilted < nadir
    assert smallest_person_px(1400.0, 100.0, -25.0, 40.0) == 0.0  # the horizon is in view


@given(st.floats(0.0, 500.0))
@settings(max_examples=200, deadline=None)
def test_the_scale_keeps_people_wide_enough_and_never_enlarges(person_px: float) -> None:
    scale = input_scale(person_px)
    assert 0.0 < scale <= 1.0
    assert scale == 1.0 or person_px * scale >= MIN_PERSON_PX - 1e-9
    assert (scale / SCALE_STEP) == pytest.approx(round(scale / SCALE_STEP))
    if scale < 1.0:  # and it is the smallest such step
        assert person_px * (scale - SCALE_STEP) < MIN_PERSON_PX


def test_small_people_keep_the_whole_frame() -> None:
    assert input_scale(6.5) == 1.0 and input_scale(float("nan")) == 1.0 and input_scale(MIN_PERSON_PX) == 1.0


class _OnePerson:
    """A stand-in localiser: one person at the centre of the 2 x 2 block at (20, 10) of what it sees."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, ...]] = []

    def __call__(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.seen.append(bgr.shape)
        return np.array([[20.0, 10.0, 0.9]]), np.zeros((16, bgr.shape[0] // 2, bgr.shape[1] // 2), np.float32)


def test_points_come_back_in_the_frames_pixels() -> None:
    inner = _OnePerson()
    scaled = ScaledLocaliser(inner, 0.5)  # type: ignore[arg-type]
    found, features = scaled(np.zeros((100, 200, 3), np.uint8))
    assert inner.seen == [(50, 100, 3)] and features.shape == (16, 25, 50)
    # pixel 20 of the half-size frame covers frame pixels 40 and 41: its centre, 40.5
    assert found[0, :2].tolist() == [40.5, 20.5] and found[0, 2] == 0.9
    whole = ScaledLocaliser(inner, 1.0)  # type: ignore[arg-type]
    assert whole(np.zeros((100, 200, 3), np.uint8))[0][0, :2].tolist() == [20.0, 10.0]


@pytest.mark.parametrize("scale", [0.0, -0.5, 1.5, float("nan")])
def test_a_scale_outside_zero_to_one_is_refused(scale: float) -> None:
    with pytest.raises(ConfigError, match="scale"):
        ScaledLocaliser(_OnePerson(), scale)  # type: ignore[arg-type]


def test_shrunk_frames_find_the_people_of_the_whole_frame(tmp_path) -> None:
    """On a low flight (people about 25 px wide), the shipped localiser at the chosen scale finds
    nearly the people it finds in the whole frame, at nearly the same places."""
    from dataclasses import replace

    from crowdtrack.io.training_data import read_rgb
    from crowdtrack.io.weights import load_localiser
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    config, base = load_preset("upcount-like")
    config = replace(config, frames=1, camera=replace(config.camera, width=960, height=540, hfov_deg=30.0))
    clip = simulate_clip(config, 11, tmp_path / "clip", base, images=True)
    rgb = read_rgb(next((clip / "img1").iterdir()))
    person = smallest_person_px(480 / math.tan(math.radians(15.0)), 40.0)
    scale = input_scale(person)
    assert 0.4 < scale < 0.7
    localiser = load_localiser()
    whole, _ = localiser(np.ascontiguousarray(rgb[..., ::-1]))
    shrunk, _ = ScaledLocaliser(localiser, scale)(np.ascontiguousarray(rgb[..., ::-1]))
    confident = whole[whole[:, 2] > 0.5]
    assert len(confident) > 20
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(shrunk[:, :2]).query(confident[:, :2])
    assert np.mean(dist < 4.0) > 0.9
