"""The procedural crowd, real trajectories on the ground, the flight plan and its telemetry."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.sim.crowd import CrowdConfig, procedural_crowd, trajectory_crowd
from crowdtrack.sim.flight import FlightConfig, FlightSegment, fly, telemetry_rows
from crowdtrack.types import MotTable


def _crowd(seed: int = 0, **kw: object):
    return procedural_crowd(CrowdConfig(**kw), 250, 25.0, (60.0, 40.0), np.random.default_rng(seed))


def test_walkers_walk_at_human_speeds_and_some_stand() -> None:
    crowd = _crowd(people=300, standing_fraction=0.3)
    same = crowd.ids[1:] == crowd.ids[:-1]
    speed = np.linalg.norm(np.diff(crowd.xy, axis=0), axis=2)[same] * 25.0
    walking = crowd.moving[1:][same]
    assert 0.8 <= np.median(speed[walking]) <= 1.8
    assert np.median(speed[~walking]) < 0.3  # standing (or stopped) people barely move
    assert speed.max() < 5.0  # nobody jumps


def test_people_leave_and_new_ones_enter() -> None:
    crowd = _crowd(people=100, standing_fraction=0.0)
    assert crowd.num_ids > 100
    assert (np.abs(crowd.xy) <= [30.0 + 3.0, 20.0 + 3.0]).all()  # within the area (groups spill a little)


def test_crowd_is_deterministic() -> None:
    a, b, c = _crowd(3), _crowd(3), _crowd(4)
    np.testing.assert_array_equal(a.xy, b.xy)
    assert not np.array_equal(a.xy, c.xy)


def test_crowd_config_is_checked() -> None:
    with pytest.raises(ConfigError, match="standing_fraction"):
        CrowdConfig(standing_fraction=1.5)
    with pytest.raises(ConfigError, match="speed_mps"):
        CrowdConfig(speed_mps=(2.0, 1.0))


def test_trajectories_are_scaled_to_metres_around_the_image_centre() -> None:
    gt = MotTable.from_points(np.array([1, 2, 2]), np.array([7, 7, 9]), np.array([[960.0, 540.0], [970.0, 540.0],
                                                                                  [960.0, 440.0]]), np.ones(3))
    crowd = trajectory_crowd(gt, 3, 0.05, (1920, 1080))
    assert crowd.present.tolist() == [[True, False], [True, True], [False, False]]
    np.testing.assert_allclose(crowd.xy[1], [[0.5, 0.0], [0.0, 5.0]])  # right is east, up is north


def test_flight_follows_its_plan() -> None:
    cfg = FlightConfig(altitude_m=50.0, heading_deg=10.0, vibration_deg=0.0, vibration_m=0.0,
                       segments=(FlightSegment(2.0, (2.0, -1.0), 5.0, 3.0),))
    flight = fly(cfg, 100, 25.0, np.random.default_rng(0))
    assert flight.east_m[50] == pytest.approx(4.0)
    assert flight.north_m[50] == pytest.approx(-2.0)
    assert flight.alt_m[99] == pytest.approx(56.0)
    assert flight.heading_deg[99] == pytest.approx(20.0)
    rows = telemetry_rows(flight, cfg)
    assert rows[0][:3] == (1, 0.0, pytest.approx(cfg.origin_lat))
    assert rows[-1][1] == pytest.approx(99 / 25.0)


def test_flight_outside_its_altitude_range_is_refused() -> None:
    cfg = FlightConfig(altitude_m=30.0, segments=(FlightSegment(10.0, climb_mps=-3.0),))
    with pytest.raises(ConfigError, match="altitude"):
        fly(cfg, 300, 25.0, np.random.default_rng(0))
