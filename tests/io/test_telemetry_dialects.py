"""Every telemetry dialect parses its real-layout fixture (tests/fixtures/telemetry/) to the values written in it."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry import read_telemetry, sniff
from crowdtrack.io.telemetry.dji_srt import ASSUMED_ZONE, parse_srt

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "telemetry"


def _copy(tmp_path: Path, name: str, text: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def test_crowdtrack_csv_is_read_at_full_precision() -> None:
    path = FIXTURES / "crowdtrack.csv"
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    tel = read_telemetry(path)
    assert tel.dialect == "crowdtrack-csv" and len(tel) == 5
    np.testing.assert_array_equal(tel.lat, table[:, 2])
    np.testing.assert_array_equal(tel.lon, table[:, 3])
    np.testing.assert_array_equal(tel.alt_m, table[:, 4])
    np.testing.assert_array_equal(tel.heading_deg, table[:, 5])
    np.testing.assert_array_equal(tel.pitch_deg, table[:, 6])
    assert tel.roll_deg is None and tel.focal_mm is None and tel.start_utc is None
    assert tel.time_s.tolist() == [0.0, 0.04, 0.08, 0.12, 0.16]
    assert tel.line.tolist() == [2, 3, 4, 5, 6]
    assert tel.lat_resolution_deg < 1e-12


def test_upcount_gps_is_time_lat_lon_alt_without_angles() -> None:
    tel = read_telemetry(FIXTURES / "upcount_gps.txt")
    assert tel.dialect == "upcount-gps"
    assert tel.time_s.tolist() == [0.0, 0.033, 0.067, 0.1, 0.133]
    assert tel.lat.tolist() == [52.4064, 52.4064, 52.4065, 52.4065, 52.4065]
    assert tel.lon.tolist() == [16.9252, 16.9252, 16.9252, 16.9253, 16.9253]
    assert tel.alt_m.tolist() == [60.1, 60.1, 60.2, 60.2, 60.3]
    assert tel.heading_deg is None and tel.pitch_deg is None and tel.start_utc is None
    assert tel.lat_resolution_deg == 1e-4 and tel.line.tolist() == [1, 2, 3, 4, 5]


def test_mini2_comma_style_gives_longitude_first() -> None:
    tel = read_telemetry(FIXTURES / "dji_mini2.srt")
    assert tel.dialect == "dji-srt-comma"
    assert tel.lat.tolist() == [52.4064, 52.4064, 52.4064, 52.4065]  # GPS (16.9252, 52.4064, 18): lon, lat, sats
    assert tel.lon.tolist() == [16.9252, 16.9252, 16.9253, 16.9253]
    assert tel.alt_m.tolist() == [98.0, 98.0, 98.1, 98.1]  # H, not D and not H.S
    assert tel.time_s.tolist() == [0.0, 0.033, 0.066, 0.1]
    assert tel.line.tolist() == [2, 6, 10, 14]
    assert tel.heading_deg is None and tel.start_utc is None and tel.lat_resolution_deg == 1e-4


def test_bracket_style_gives_rel_alt_focal_and_start_time() -> None:
    tel = read_telemetry(FIXTURES / "dji_mini3_bracket.srt")
    assert tel.dialect == "dji-srt-bracket"
    assert tel.lat.tolist() == [52.406412, 52.406413, 52.406415]
    assert tel.lon.tolist() == [16.925203, 16.925205, 16.925208]
    assert tel.alt_m.tolist() == [61.1, 61.1, 61.2]  # rel_alt, not abs_alt
    assert tel.focal_mm.tolist() == [24.0, 24.0, 24.0]
    assert tel.start_utc == datetime(2024, 8, 7, 12, 34, 24, 380000, tzinfo=UTC)
    assert tel.heading_deg is None and tel.lat_resolution_deg == 1e-6


def test_the_subtitle_clock_is_read_as_utc_unless_the_zone_is_given() -> None:
    path = FIXTURES / "dji_mini3_bracket.srt"
    tel = parse_srt(path.read_text(encoding="utf-8"), path, zone=timezone(timedelta(hours=2)))  # CEST
    assert tel.start_utc == datetime(2024, 8, 7, 10, 34, 24, 380000, tzinfo=UTC)
    assert ASSUMED_ZONE is UTC


def test_gimbal_angles_give_heading_pitch_roll() -> None:
    tel = read_telemetry(FIXTURES / "dji_gimbal.srt")
    assert tel.dialect == "dji-srt-bracket"
    np.testing.assert_allclose(tel.heading_deg, [217.5, 217.3, 217.1])  # gb_yaw -142.5 clockwise from north
    assert tel.pitch_deg.tolist() == [-28.7, -28.8, -28.8]
    assert tel.roll_deg.tolist() == [0.0, 0.1, 0.1]
    assert tel.lat[0] == -37.920295 and tel.lon[0] == 176.456417 and tel.focal_mm[0] == 40.0


def test_legacy_firmware_writes_focal_x10_longtitude_and_microseconds() -> None:
    tel = read_telemetry(FIXTURES / "dji_air2s_legacy.srt")
    assert tel.focal_mm.tolist() == [24.0, 24.0, 24.0]  # focal_len : 240
    assert tel.lon.tolist() == [2.234156, 2.234147, 2.234139]  # [longtitude : ...]
    assert tel.lat[0] == 41.424724 and tel.alt_m.tolist() == [10.2, 10.3, 10.3]
    assert tel.start_utc == datetime(2022, 8, 7, 13, 40, 40, 774808, tzinfo=UTC)  # 40,774,808


def test_p4rtk_prefers_the_gimbal_angles() -> None:
    tel = read_telemetry(FIXTURES / "dji_p4rtk.srt")
    assert tel.dialect == "dji-srt-pry"
    assert tel.lat.tolist() == [-34.237922, -34.237911, -34.237873]  # GPS (lon, lat, sats)
    assert tel.lon.tolist() == [-58.851745, -58.85174, -58.851723]
    assert tel.heading_deg.tolist() == [110.4, 110.5, 110.8]  # G.PRY yaw, not F.PRY's 110.1
    assert tel.pitch_deg.tolist() == [-24.4, -24.4, -24.4] and tel.roll_deg.tolist() == [0.0, 0.0, 0.0]
    assert tel.alt_m.tolist() == [85.8, 85.83, 85.94] and tel.time_s.tolist() == [0.0, 1.0, 2.0]


def test_pry_without_gimbal_takes_the_aircraft_yaw(tmp_path: Path) -> None:
    text = (FIXTURES / "dji_p4rtk.srt").read_text(encoding="utf-8")
    text = "\n".join(line.split(", G.PRY")[0] for line in text.split("\n"))
    tel = read_telemetry(_copy(tmp_path, "DJI_0002.SRT", text))
    assert tel.heading_deg.tolist() == [110.1, 110.3, 110.2] and tel.pitch_deg is None and tel.roll_deg is None


@pytest.mark.parametrize("encoding", ["utf-16-le", "utf-16-be", "utf-8-sig", "utf-16-le-no-bom"])
def test_encodings_give_the_same_telemetry(tmp_path: Path, encoding: str) -> None:
    text = (FIXTURES / "dji_mini3_bracket.srt").read_text(encoding="utf-8").replace("\n", "\r\n")
    bom = {"utf-16-le": b"\xff\xfe", "utf-16-be": b"\xfe\xff", "utf-8-sig": b"", "utf-16-le-no-bom": b""}[encoding]
    raw = bom + text.encode(encoding.removesuffix("-no-bom"))
    tel = read_telemetry(_copy(tmp_path, "DJI_0001.SRT", raw))
    ref = read_telemetry(FIXTURES / "dji_mini3_bracket.srt")
    for name in ("time_s", "lat", "lon", "alt_m", "focal_mm", "line"):
        np.testing.assert_array_equal(getattr(tel, name), getattr(ref, name))
    assert tel.start_utc == ref.start_utc


def test_the_committed_utf16_fixture_reads_like_its_utf8_twin() -> None:
    tel, ref = read_telemetry(FIXTURES / "dji_mini3_bracket_utf16le.srt"), read_telemetry(
        FIXTURES / "dji_mini3_bracket.srt")
    np.testing.assert_array_equal(tel.lat, ref.lat)
    np.testing.assert_array_equal(tel.line, ref.line)


def test_matrice_300_writes_latitude_first_and_a_barometric_height(tmp_path: Path) -> None:
    text = ("1\n00:00:00,000 --> 00:00:01,000\n2022.06.21 16:06:17\nGPS(36.6146,-6.1120,0.0M) BAROMETER:0.3M\n\n"
            "2\n00:00:01,000 --> 00:00:02,000\n2022.06.21 16:06:18\nGPS(36.6146,-6.1120,0.0M) BAROMETER:0.8M\n\n")
    tel = read_telemetry(_copy(tmp_path, "m300.srt", text))
    assert tel.dialect == "dji-srt-comma" and tel.lat.tolist() == [36.6146] * 2 and tel.lon.tolist() == [-6.112] * 2
    assert tel.alt_m.tolist() == [0.3, 0.8] and tel.start_utc == datetime(2022, 6, 21, 16, 6, 17, tzinfo=UTC)


def test_mavic_pro_home_line_date_and_barometer(tmp_path: Path) -> None:
    text = ("1\n00:00:01,000 --> 00:00:02,000\nHOME(149.0251,-20.2532) 2017.08.05 14:11:51\n"
            "GPS(149.0251,-20.2533,16) BAROMETER:1.9\nISO:100 Shutter:60 EV: Fnum:2.2\n\n"
            "2\n00:00:02,000 --> 00:00:03,000\nHOME(149.0251,-20.2532) 2017.08.05 14:11:52\n"
            "GPS(149.0252,-20.2533,16) BAROMETER:2.0\nISO:100 Shutter:60 EV: Fnum:2.2\n\n")
    tel = read_telemetry(_copy(tmp_path, "mavic_pro.SRT", text))
    assert tel.lat.tolist() == [-20.2533] * 2 and tel.lon.tolist() == [149.0251, 149.0252]
    assert tel.alt_m.tolist() == [1.9, 2.0] and tel.time_s.tolist() == [1.0, 2.0]
    assert tel.start_utc == datetime(2017, 8, 5, 14, 11, 50, tzinfo=UTC)  # the first block is 1 s into the video


def test_mavic_air2_radians_are_turned_into_degrees(tmp_path: Path) -> None:
    blocks = [f"{i + 1}\n00:00:00,{33 * i:03d} --> 00:00:00,{33 * i + 33:03d}\n<font size=\"36\">SrtCnt : {i + 1}\n"
              f"[latitude: {0.91466 + i * 1e-6:.6f}] [longitude: {0.29540 + i * 1e-6:.6f}] "
              "[rel_alt: 50.0 abs_alt: 130.0] </font>\n" for i in range(3)]
    tel = read_telemetry(_copy(tmp_path, "air2.srt", "\n".join(blocks)))
    np.testing.assert_allclose(tel.lat, np.degrees([0.91466, 0.914661, 0.914662]))
    assert 52.0 < tel.lat[0] < 53.0 and 16.0 < tel.lon[0] < 17.5
    assert tel.lat_resolution_deg == pytest.approx(np.degrees(1e-6))


def test_sea_level_altitude_alone_is_refused(tmp_path: Path) -> None:
    text = ("1\n00:00:00,000 --> 00:00:00,016\n<font size=\"36\">FrameCnt : 1, DiffTime : 16ms\n"
            "2020-04-02 15:19:58,720,764\n[iso : 120] [focal_len : 240] [latitude : 31.452012] "
            "[longtitude : 74.398751] [altitude: 213.983002] </font>\n")
    with pytest.raises(InputError, match="above sea level, not rel_alt"):
        read_telemetry(_copy(tmp_path, "m2zoom.SRT", text))


def test_airdata_feet_become_metres_and_time_starts_at_the_recording() -> None:
    tel = read_telemetry(FIXTURES / "airdata.csv")
    assert tel.dialect == "airdata-csv"
    np.testing.assert_allclose(tel.time_s, np.arange(-3, 5) / 10, atol=1e-12)  # isVideo 0 -> 1 at row 4
    np.testing.assert_allclose(tel.alt_m, (196.9 + 0.3 * np.arange(8)) * 0.3048, atol=1e-9)
    np.testing.assert_allclose(tel.heading_deg, 90.1 + 0.1 * np.arange(8))  # gimbal_heading, not compass_heading
    assert tel.pitch_deg[0] == -89.9 and tel.roll_deg[0] == 0.0 and tel.line.tolist() == list(range(2, 10))
    assert tel.start_utc == datetime(2024, 8, 7, 12, 34, 20, tzinfo=UTC) and tel.lat_resolution_deg == 1e-7


def test_airdata_in_meters_without_gimbal_or_isvideo(tmp_path: Path) -> None:
    text = ("time(millisecond),datetime(utc),latitude,longitude,height_above_takeoff(meters),"
            " compass_heading(degrees)\n"
            "500,2024-08-07 12:34:20,52.4064000,16.9252000,60.0,350.0\n"
            "600,2024-08-07 12:34:20,52.4064010,16.9252010,60.5,-10.0\n")
    tel = read_telemetry(_copy(tmp_path, "flight.csv", text))
    assert tel.alt_m.tolist() == [60.0, 60.5] and tel.time_s.tolist() == [0.0, 0.1]
    assert tel.heading_deg.tolist() == [350.0, 350.0] and tel.pitch_deg is None


def test_flightreader_latin1_nul_sep_line_and_gimbal_yaw() -> None:
    tel = read_telemetry(FIXTURES / "flightreader.csv")
    assert tel.dialect == "flightreader-csv"
    np.testing.assert_allclose(tel.time_s, [-0.2, -0.1, 0.0, 0.1, 0.2, 0.3], atol=1e-12)  # Recording from row 3
    np.testing.assert_allclose(tel.heading_deg, [180.8, 180.6, 180.4, 180.2, 180.0, 179.8])  # GIMBAL.yaw -179.2...
    assert tel.alt_m.tolist() == [60.0, 60.1, 60.2, 60.3, 60.4, 60.5] and tel.pitch_deg[0] == -89.9
    assert tel.start_utc == datetime(2024, 8, 7, 12, 34, 20, 200000, tzinfo=UTC)
    assert tel.line.tolist() == [3, 4, 5, 6, 7, 8] and tel.lat_resolution_deg == 1e-8


def test_flightreader_feet_and_local_time(tmp_path: Path) -> None:
    text = ("CUSTOM.updateTime [local],OSD.latitude,OSD.longitude,OSD.height [ft],OSD.yaw\n"
            "2024/08/07 14:34:20.000,52.4064,16.9252,196.85,10\n2024/08/07 14:34:20.100,52.4064,16.9252,200,11\n")
    tel = read_telemetry(_copy(tmp_path, "log.csv", text))
    np.testing.assert_allclose(tel.alt_m, [60.0, 60.96], atol=1e-3)
    assert tel.start_utc is None and tel.heading_deg.tolist() == [10.0, 11.0]


@pytest.mark.parametrize("fixture, fmt", [("crowdtrack.csv", "crowdtrack"), ("upcount_gps.txt", "upcount"),
                                          ("dji_mini2.srt", "srt"), ("airdata.csv", "airdata"),
                                          ("flightreader.csv", "flightreader")])
def test_sniffing_agrees_with_the_forced_format(fixture: str, fmt: str) -> None:
    path = FIXTURES / fixture
    assert sniff(path.read_text(encoding="iso-8859-1")) == fmt
    np.testing.assert_array_equal(read_telemetry(path).lat, read_telemetry(path, fmt=fmt).lat)


def _comma_block(k: int, gps: str, height: str) -> str:
    t = k * 33
    return (f"{k + 1}\n00:00:{t // 1000:02d},{t % 1000:03d} --> 00:00:{(t + 33) // 1000:02d},{(t + 33) % 1000:03d}\n"
            f"F/2.8, SS 1667.11, ISO 100, EV 0, DZOOM 1.000, GPS ({gps}), D 10.00m, H {height}, H.S 0.00m/s\n")


def test_heights_in_feet_become_metres() -> None:
    from crowdtrack.io.telemetry.dji_srt import parse_srt

    text = "\n".join(_comma_block(k, "16.9252, 52.4064, 12", "328.08ft") for k in range(3))
    tel = parse_srt(text, Path("DJI_0002.SRT"))
    np.testing.assert_allclose(tel.alt_m, 328.08 * 0.3048)  # 100.0 m


def test_blocks_before_the_gps_fix_are_left_out() -> None:
    """DJI writes 0, 0 until the GPS has a fix: those blocks are dropped, not put in the Gulf of Guinea."""
    from crowdtrack.io.telemetry.dji_srt import parse_srt

    text = "\n".join(_comma_block(k, "0.0, 0.0, 0" if k < 2 else "16.9252, 52.4064, 12", "98.00m") for k in range(5))
    tel = parse_srt(text, Path("DJI_0003.SRT"))
    assert len(tel) == 3 and tel.time_s[0] == pytest.approx(0.066) and (tel.lat == 52.4064).all()
    none = "\n".join(_comma_block(k, "0.0, 0.0, 0", "98.00m") for k in range(3))
    with pytest.raises(InputError, match="no GPS fix"):
        parse_srt(none, Path("DJI_0004.SRT"))


def test_a_flight_log_that_starts_while_recording_aligns_to_its_first_row() -> None:
    from crowdtrack.io.telemetry.flight_log import parse_airdata

    header = ("time(millisecond),datetime(utc),latitude,longitude,height_above_takeoff(meters),"
              "compass_heading(degrees),isVideo")
    rows = [f"{100 * k},2024-08-07 12:34:20,52.4064,16.9252,{50 + k},90.0,{v}"
            for k, v in enumerate([1, 1, 0, 0, 1, 1])]
    tel = parse_airdata("\n".join([header, *rows]) + "\n", Path("log.csv"))
    assert tel.time_s[0] == 0.0 and tel.alt_m[0] == 50.0  # not the second recording, at row 4
