"""Batched geo-referencing: equal to the one-pose camera functions, exact on simulated clips, and
within the error bounds of the geo spec when the telemetry is off."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.geo.camera import HEAD_HEIGHT_M, Intrinsics, Pose, footprint, pixel_to_ground
from crowdtrack.geo.georef import FramePoses, footprints, georeference, ground_to_pixel
from crowdtrack.sim.clip import ground_truth, plan
from crowdtrack.sim.config import load_preset

K4 = Intrinsics.from_hfov(3840, 2160, 73.0)


def poses_of(intr: Intrinsics, *pose: Pose, fps: float = 25.0) -> FramePoses:
    cols = [np.array([getattr(p, k) for p in pose]) for k in
            ("east_m", "north_m", "alt_m", "heading_deg", "pitch_deg", "roll_deg")]
    return FramePoses.from_arrays(intr, 52.4064, 16.9252, *cols, fps=fps)


random_poses = st.lists(st.builds(Pose, east_m=st.floats(-500, 500), north_m=st.floats(-500, 500),
                                  alt_m=st.floats(5, 300), heading_deg=st.floats(0, 360),
                                  pitch_deg=st.floats(-90, -30), roll_deg=st.floats(-5, 5)), min_size=1, max_size=5)


@settings(max_examples=200, deadline=None)
@given(pose=random_poses, seed=st.integers(0, 2**16), h=st.sampled_from([0.0, HEAD_HEIGHT_M]))
def test_batched_rays_equal_the_single_pose_ones_and_come_back_to_the_pixel(pose: list[Pose], seed: int,
                                                                             h: float) -> None:
    rng = np.random.default_rng(seed)
    poses = poses_of(K4, *pose)
    frame = rng.integers(1, len(pose) + 1, 40)
    uv = rng.uniform([0, 0], [3840, 2160], (40, 2))
    got = georeference(poses, frame, uv, h)
    want = np.concatenate([pixel_to_ground(K4, pose[f - 1], uv[i:i + 1], h) for i, f in enumerate(frame)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    ok = np.isfinite(got).all(axis=1)
    np.testing.assert_allclose(ground_to_pixel(poses, frame[ok], got[ok], h), uv[ok], rtol=0, atol=1e-9)


def test_batched_footprints_equal_the_single_pose_ones() -> None:
    pose = [Pose(alt_m=60.0, heading_deg=17.0), Pose(3.0, 4.0, 80.0, 200.0, -40.0, 2.0)]
    rings = footprints(poses_of(K4, *pose), max_range_m=300.0)
    for i, p in enumerate(pose):
        np.testing.assert_allclose(rings[i], footprint(K4, p, max_range_m=300.0), atol=1e-9)


def test_a_camera_below_the_ground_is_refused_and_rays_below_the_camera_miss() -> None:
    from crowdtrack.errors import InputError

    with pytest.raises(InputError, match="above the ground"):
        poses_of(K4, Pose(alt_m=-1.0))
    low = poses_of(K4, Pose(alt_m=1.0))  # under the head-height plane: no head seen from below
    assert np.isnan(georeference(low, np.array([1]), np.array([[1920.0, 1080.0]]))).all()


def sim_case(preset: str = "upcount-like", frames: int = 100, seed: int = 7):
    """A simulated flight, its image ground truth, and each row's true ground position."""
    config, base = load_preset(preset)
    config = replace(config, frames=frames)
    truth, flight = ground_truth(config, seed, base)
    _, crowd, _ = plan(config, seed, base)
    f, slot = np.nonzero(crowd.present)
    key = (f + 1) * 10**7 + crowd.ids[f, slot]
    order = np.argsort(key)
    at = order[np.searchsorted(key[order], truth.frame * 10**7 + truth.id)]
    xy = crowd.xy[f[at], slot[at]]
    poses = FramePoses.from_arrays(config.camera.intrinsics, 52.4064, 16.9252, flight.east_m, flight.north_m,
        flight.alt_m,
                       flight.heading_deg, flight.pitch_deg, flight.roll_deg, fps=config.fps)
    return truth, xy, poses


def test_a_simulated_moving_turning_climbing_flight_is_georeferenced_to_a_micrometre() -> None:
    truth, xy, poses = sim_case()
    assert len(truth) > 1000 and np.ptp(poses.alt_m) > 1.0 and np.ptp(poses.heading_deg) > 1.0
    got = georeference(poses, truth.frame, truth.xy)
    assert np.abs(got - xy).max() < 1e-6


@pytest.mark.parametrize(("d_alt", "d_heading_deg"), [(0.05, 0.0), (0.0, 2.0), (-0.05, -2.0)])
def test_telemetry_errors_stay_within_the_spec_bound(d_alt: float, d_heading_deg: float) -> None:
    """Altitude off by dH moves a point by r dH / H (r: its distance from nadir), heading off by dpsi by r dpsi."""
    truth, xy, poses = sim_case()
    i = truth.frame - 1
    off = replace(poses, path=replace(poses.path, alt_m=poses.alt_m * (1 + d_alt),
                                      heading_deg=poses.heading_deg + d_heading_deg))
    got = georeference(off, truth.frame, truth.xy)
    r = np.hypot(xy[:, 0] - poses.east_m[i], xy[:, 1] - poses.north_m[i])
    drop = poses.alt_m[i] - HEAD_HEIGHT_M
    bound = r * abs(d_alt) * poses.alt_m[i] / drop + r * np.radians(abs(d_heading_deg))
    err = np.hypot(*(got - xy).T)
    assert (err <= bound * (1 + 1e-3) + 1e-6).all()
    assert err.max() > 0.5 * bound.max()  # the bound is tight, not vacuous
