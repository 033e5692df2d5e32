"""The pinhole camera against the known answers of the geo spec, and round trips over random poses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.geo.camera import Intrinsics, Pose, footprint, pixel_to_ground, plane_homography, project

K4 = Intrinsics.from_hfov(3840, 2160, 73.0)


@pytest.mark.parametrize(("pose", "uv", "expected"), [
    (Pose(alt_m=60.0), (1920.0, 1080.0), (0.0, 0.0)),
    (Pose(alt_m=60.0), (3840.0, 1080.0), (44.398, 0.0)),
    (Pose(alt_m=60.0), (1920.0, 0.0), (0.0, 24.974)),
    (Pose(alt_m=60.0, heading_deg=90.0), (3840.0, 1080.0), (0.0, -44.398)),
    (Pose(alt_m=60.0, heading_deg=30.0, pitch_deg=-45.0), (1920.0, 1080.0), (30.0, 51.962)),
])
def test_known_answers(pose: Pose, uv: tuple[float, float], expected: tuple[float, float]) -> None:
    got = pixel_to_ground(K4, pose, np.array([uv]))[0]
    np.testing.assert_allclose(got, expected, atol=1e-3)


def test_ray_above_the_horizon_meets_no_ground() -> None:
    assert np.isnan(pixel_to_ground(K4, Pose(alt_m=60.0, pitch_deg=0.0), np.array([[1920.0, 1000.0]]))).all()


def test_rotation_is_proper() -> None:
    r = Pose(heading_deg=33.0, pitch_deg=-61.0, roll_deg=4.0).rotation()
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


poses = st.builds(Pose, east_m=st.floats(-500, 500), north_m=st.floats(-500, 500), alt_m=st.floats(5, 300),
                  heading_deg=st.floats(0, 360), pitch_deg=st.floats(-90, -30), roll_deg=st.floats(-5, 5))


@settings(max_examples=300, deadline=None)
@given(pose=poses, u=st.floats(0, 3840), v=st.floats(0, 2160), h=st.sampled_from([0.0, 1.7]))
def test_pixel_ground_pixel_round_trip(pose: Pose, u: float, v: float, h: float) -> None:
    ground = pixel_to_ground(K4, pose, np.array([[u, v]]), height_m=h)
    uv, depth = project(K4, pose, np.column_stack([ground, [h]]))
    assert depth[0] > 0
    np.testing.assert_allclose(uv[0], [u, v], atol=1e-7)
    q = plane_homography(K4, pose, h) @ np.array([*ground[0], 1.0])
    np.testing.assert_allclose(q[:2] / q[2], [u, v], atol=1e-7)


def test_footprint_is_counter_clockwise_and_the_nadir_area() -> None:
    poly = footprint(K4, Pose(alt_m=60.0, heading_deg=17.0))
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    tan_h, tan_v = 1920 / K4.fx, 1080 / K4.fy
    assert area == pytest.approx(4 * 60.0**2 * tan_h * tan_v, rel=1e-9)
    oblique = footprint(K4, Pose(alt_m=60.0, pitch_deg=-10.0), max_range_m=300.0)
    assert np.hypot(oblique[:, 0], oblique[:, 1]).max() <= 300.0 + 1e-9
