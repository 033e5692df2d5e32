"""Telemetry to frames: known answers for interpolation, angles, offset and the ends; GPS smoothing; properties."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.telemetry import Telemetry, align, read_telemetry, smoothing_window_s
from crowdtrack.sim.flight import FlightConfig, FlightSegment, fly, write_telemetry

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "telemetry"
LAT0, LON0 = 52.4064, 16.9252


def _tel(time_s: np.ndarray, *, alt: np.ndarray | None = None, heading: np.ndarray | None = None,
         pitch: np.ndarray | None = None, lat: np.ndarray | None = None, lon: np.ndarray | None = None,
         resolution: float = 1e-12, dialect: str = "dji-srt-bracket", start: datetime | None = None) -> Telemetry:
    n = len(time_s)
    return Telemetry(Path("t.srt"), dialect, np.asarray(time_s, float), np.full(n, LAT0) if lat is None else lat,
                     np.full(n, LON0) if lon is None else lon, np.full(n, 60.0) if alt is None else alt, heading, pitch,
                     None, None, start, np.arange(1, n + 1), resolution)


def test_interpolation_at_frame_times() -> None:
    # samples at 0, 1, 2 s; at 4 fps frame f is read at (f - 1) / 4 s: 10 -> 20 over the first second,
    # 20 -> 40 over the next
    tel = _tel(np.array([0.0, 1.0, 2.0]), alt=np.array([10.0, 20.0, 40.0]), heading=np.zeros(3))
    ft = align(tel, 9, 4.0)
    assert ft.frame.tolist() == list(range(1, 10))
    assert ft.time_s.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]
    assert ft.alt_m.tolist() == [10.0, 12.5, 15.0, 17.5, 20.0, 25.0, 30.0, 35.0, 40.0]


@pytest.mark.parametrize("a, b, mid", [pytest.param(359.0, 1.0, 0.0, id="359-to-1"),
                                       pytest.param(1.0, 359.0, 0.0, id="1-to-359"),
                                       pytest.param(350.0, 20.0, 5.0, id="350-to-20"),
                                       pytest.param(170.0, 190.0, 180.0, id="170-to-190")])
def test_heading_takes_the_shorter_arc(a: float, b: float, mid: float) -> None:
    ft = align(_tel(np.array([0.0, 1.0]), heading=np.array([a, b])), 3, 2.0)
    assert ft.heading_deg.tolist() == [a, mid, b]


def test_pitch_is_unwrapped_but_not_wrapped() -> None:
    tel = _tel(np.array([0.0, 1.0]), heading=np.zeros(2), pitch=np.array([-89.0, -91.0]))
    assert align(tel, 3, 2.0).pitch_deg.tolist() == [-89.0, -90.0, -91.0]


def test_offset_shifts_the_telemetry_clock_and_start_time() -> None:
    start = datetime(2024, 8, 7, 12, 0, 0, tzinfo=UTC)
    tel = _tel(np.arange(0.0, 3.0), alt=np.array([10.0, 20.0, 30.0]), heading=np.zeros(3), start=start)
    ft = align(tel, 3, 2.0, offset_s=0.5)  # frames at video 0, 0.5, 1.0 s read telemetry 0.5, 1.0, 1.5 s
    assert ft.alt_m.tolist() == [15.0, 20.0, 25.0] and ft.time_s.tolist() == [0.0, 0.5, 1.0]
    assert ft.start_utc == start + timedelta(seconds=0.5) and "start_utc" not in ft.assumed


def test_ends_are_held_within_one_and_a_half_intervals_and_refused_beyond() -> None:
    tel = _tel(np.arange(11) / 10, alt=np.arange(11.0) + 50, heading=np.zeros(11))  # 0.0-1.0 s every 0.1 s
    held = align(tel, 12, 10.0)  # the last frame at 1.1 s: 1 interval past the end
    assert held.alt_m[-1] == 60.0 and held.alt_m[-2] == 60.0
    early = align(tel, 2, 10.0, offset_s=-0.14)
    assert early.alt_m[0] == 50.0
    with pytest.raises(InputError, match=r"telemetry covers 0\.0-1\.0 s, the video 0\.0-1\.2 s"):
        align(tel, 13, 10.0)  # 1.2 s: 2 intervals past
    with pytest.raises(InputError, match=r"the video -0\.2-0\.8 s"):
        align(tel, 11, 10.0, offset_s=-0.16)


def test_options_override_and_assumed_lists_what_the_file_lacked() -> None:
    tel = _tel(np.array([0.0, 1.0]), heading=np.array([10.0, 20.0]))
    ft = align(tel, 2, 1.0, heading_deg=400.0, pitch_deg=-45.0)
    assert ft.heading_deg.tolist() == [40.0, 40.0] and ft.pitch_deg.tolist() == [-45.0, -45.0]
    assert ft.roll_deg.tolist() == [0.0, 0.0] and ft.assumed == ("pitch_deg", "roll_deg", "start_utc")
    bare = align(_tel(np.array([0.0, 1.0])), 2, 1.0, heading_deg=90.0)
    assert bare.pitch_deg.tolist() == [-90.0, -90.0]
    assert bare.assumed == ("heading_deg", "pitch_deg", "roll_deg", "start_utc")


@pytest.mark.parametrize("kwargs, field", [({"fps": 0.0}, "fps"), ({"num_frames": 0}, "num_frames"),
                                           ({"smooth_gps_s": -1.0}, "smooth_gps_s"),
                                           ({"heading_deg": float("nan")}, "heading")])
def test_bad_options_are_config_errors(kwargs: dict, field: str) -> None:
    args = {"num_frames": 2, "fps": 1.0} | kwargs
    with pytest.raises(ConfigError, match=f"^{field}:"):
        align(_tel(np.array([0.0, 1.0]), heading=np.zeros(2)), args.pop("num_frames"), args.pop("fps"), **args)


def test_crowdtrack_telemetry_round_trips_exactly(tmp_path: Path) -> None:
    """A simulated flight's own CSV, aligned, gives back its positions bit for bit (ground error 0, not 1e-6 m)."""
    cfg = FlightConfig(altitude_m=60.0, heading_deg=350.0, segments=(FlightSegment(2.0, (4.0, 3.0), 8.0),
                                                                     FlightSegment(2.0, (-2.0, 5.0), -5.0, 0.5)))
    flight = fly(cfg, 120, 30.0, np.random.default_rng(3))
    write_telemetry(tmp_path / "telemetry.csv", flight, cfg)
    ft = align(read_telemetry(tmp_path / "telemetry.csv"), 120, 30.0)
    east, north, _ = pymap3d.geodetic2enu(ft.lat, ft.lon, np.zeros(120), cfg.origin_lat, cfg.origin_lon, 0.0)
    assert np.abs(east - flight.east_m).max() < 1e-6 and np.abs(north - flight.north_m).max() < 1e-6
    table = np.loadtxt(tmp_path / "telemetry.csv", delimiter=",", skiprows=1)
    for k, name in ((2, "lat"), (3, "lon"), (4, "alt_m"), (5, "heading_deg"), (6, "pitch_deg")):
        np.testing.assert_array_equal(getattr(ft, name), table[:, k])
    assert ft.assumed == ("roll_deg", "start_utc")


def test_one_row_per_frame_puts_row_k_on_frame_k_whatever_the_time_column() -> None:
    tel = read_telemetry(FIXTURES / "upcount_gps.txt")  # times 0.033, 0.067, ... rounded to ms
    ft = align(tel, 5, 30.0, heading_deg=0.0, smooth_gps_s=0)
    np.testing.assert_array_equal(ft.alt_m, tel.alt_m)
    np.testing.assert_array_equal(ft.lat, tel.lat)


def _straight(speed_mps: float, heading_deg: float, resolution: float, seconds: float = 60.0, fps: float = 30.0
              ) -> tuple[Telemetry, np.ndarray, np.ndarray]:
    t = np.arange(round(seconds * fps)) / fps
    east, north = speed_mps * np.sin(np.radians(heading_deg)) * t, speed_mps * np.cos(np.radians(heading_deg)) * t
    lat, lon, _ = pymap3d.enu2geodetic(east, north, np.zeros(len(t)), LAT0, LON0, 0.0)
    return (_tel(t, lat=np.round(lat / resolution) * resolution, lon=np.round(lon / resolution) * resolution,
                 heading=np.full(len(t), heading_deg), resolution=resolution, dialect="dji-srt-comma"), east, north)


def _rms_m(ft: object, east: np.ndarray, north: np.ndarray) -> float:
    e, n, _ = pymap3d.geodetic2enu(ft.lat, ft.lon, np.zeros(len(east)), LAT0, LON0, 0.0)  # type: ignore[attr-defined]
    return float(np.sqrt(np.mean((e - east) ** 2 + (n - north) ** 2)))


@pytest.mark.parametrize("heading", [0.0, 45.0])
def test_smoothing_lowers_the_error_of_a_quantised_straight_flight(heading: float) -> None:
    tel, east, north = _straight(5.0, heading, 1e-4)  # 1e-4 deg: 11 m north-south, 6.8 m east-west
    raw = _rms_m(align(tel, len(tel), 30.0, smooth_gps_s=0), east, north)
    smoothed = _rms_m(align(tel, len(tel), 30.0), east, north)
    assert raw > 3.0 and smoothed < raw / 3  # measured: 3.2 -> 0.27 m (north), 3.8 -> 0.67 m (45 deg)
    assert 2.0 <= smoothing_window_s(tel) <= 10.0


def test_full_precision_telemetry_is_never_smoothed_by_default() -> None:
    tel, _, _ = _straight(5.0, 30.0, 1e-6)  # 6 decimals: full precision for this purpose
    tel = _tel(tel.time_s, lat=tel.lat + np.sin(tel.time_s), lon=tel.lon, heading=tel.heading_deg, resolution=1e-6)
    ft = align(tel, len(tel), 30.0)
    np.testing.assert_array_equal(ft.lat, tel.lat)
    np.testing.assert_array_equal(ft.lon, tel.lon)
    assert smoothing_window_s(tel) == 0.0
    assert not np.array_equal(align(tel, len(tel), 30.0, smooth_gps_s=2.0).lat, tel.lat)  # unless asked


def test_the_smoothing_window_follows_speed_within_its_bounds() -> None:
    assert smoothing_window_s(_straight(15.0, 0.0, 1e-4)[0]) == pytest.approx(2.2, abs=0.3)  # 3 x 11.1 m / 15 m/s
    assert smoothing_window_s(_straight(5.0, 0.0, 1e-4)[0]) == pytest.approx(6.7, abs=1.0)
    assert smoothing_window_s(_straight(0.5, 0.0, 1e-4)[0]) == 10.0
    assert smoothing_window_s(_straight(5.0, 0.0, 1e-5)[0]) == 2.0


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 40), fps=st.sampled_from([24.0, 25.0, 29.97, 30.0, 60.0]), seed=st.integers(0, 2**16))
def test_telemetry_sampled_at_frame_times_comes_back_unchanged(n: int, fps: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    tel = _tel(np.arange(n) / fps, alt=rng.uniform(10, 200, n), heading=rng.uniform(0, 360, n),
               pitch=rng.uniform(-90, 0, n), lat=LAT0 + rng.normal(0, 1e-3, n), lon=LON0 + rng.normal(0, 1e-3, n))
    ft = align(tel, n, fps)
    for name in ("lat", "lon", "alt_m", "heading_deg", "pitch_deg"):
        np.testing.assert_array_equal(getattr(ft, name), getattr(tel, name))  # bit for bit


def _arc(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    return np.abs((np.asarray(b) - np.asarray(a) + 180.0) % 360.0 - 180.0)


@settings(max_examples=100, deadline=None)
@given(a=st.floats(0, 359.99), b=st.floats(0, 359.99), steps=st.integers(2, 12))
def test_interpolated_heading_stays_on_the_shorter_arc(a: float, b: float, steps: int) -> None:
    ft = align(_tel(np.array([0.0, 1.0]), heading=np.array([a, b])), steps + 1, float(steps))
    assert np.all((ft.heading_deg >= 0) & (ft.heading_deg < 360))
    np.testing.assert_allclose(_arc(a, ft.heading_deg) + _arc(ft.heading_deg, b), _arc(a, b), atol=1e-9)
    np.testing.assert_allclose(_arc(a, ft.heading_deg), np.arange(steps + 1) / steps * _arc(a, b), atol=1e-9)


def test_a_crowdtrack_csv_at_another_frame_rate_is_refused(tmp_path: Path) -> None:
    csv = tmp_path / "telemetry.csv"
    csv.write_text("frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg\n"
                   + "".join(f"{k + 1},{k / 30},52.4,16.9,50.0,0.0,-90.0\n" for k in range(10)))
    assert len(align(read_telemetry(csv), 10, 30.0)) == 10
    with pytest.raises(InputError, match="25 fps"):
        align(read_telemetry(csv), 10, 25.0)
