"""Every refusal of a telemetry file is one InputError naming the file and, where one line is at fault, the line."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.errors import InputError
from crowdtrack.io.telemetry import align, check_altitudes, read_altitudes, read_telemetry

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "telemetry"
CT = "frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg\n"
SRT_BLOCK = "{n}\n00:00:00,{a:03d} --> 00:00:00,{b:03d}\nF/2.8, SS 1667.11, ISO 100, GPS ({gps}), D 4.16m, H {h}m\n\n"


def _srt(*blocks: tuple[str, str]) -> str:
    return "".join(SRT_BLOCK.format(n=i + 1, a=33 * i, b=33 * i + 33, gps=gps, h=h)
                   for i, (gps, h) in enumerate(blocks))


AIRDATA = "time(millisecond),latitude,longitude,height_above_takeoff(feet),isVideo\n"
READER = "CUSTOM.updateTime,OSD.latitude,OSD.longitude,OSD.height [m]\n"

CASES = [
    pytest.param("t.csv", "", None, "empty file", id="empty"),
    pytest.param("t.csv", "  \n\n", None, "empty file", id="blank"),
    pytest.param("t.csv", "name,value\n1,2\n", 1, r"unknown telemetry format.*known formats: crowdtrack, upcount, "
                                                  r"srt, airdata, flightreader", id="unknown-format"),
    pytest.param("t.csv", "frame,time_s,lon,alt_m\n1,0,16.9,40\n", 1, "no 'lat' column", id="missing-column"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n2,0.04,52.4,16.9,abc,0,-90\n", 3,
                 "column 'alt_m' is 'abc', not a number", id="non-numeric"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n2,0.04,nan,16.9,40,0,-90\n", 3, "column 'lat' is NaN",
                 id="nan"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n2,0,52.4,16.9,40,0,-90\n", 3,
                 "time 0 s does not come after 0 s", id="time-not-increasing"),
    pytest.param("t.csv", CT + "1,0,95,16.9,40,0,-90\n", 2, r"latitude 95 is outside \[-90, 90\]", id="latitude"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n2,0.04,52.4,-181,40,0,-90\n", 3,
                 r"longitude -181 is outside \[-180, 180\]", id="longitude"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n2,0.04,52.4,16.9,-3,0,-90\n", 3,
                 r"altitude -3 m: altitude above ground must be positive; is rel_alt from a takeoff point above the "
                 r"scene\?", id="altitude-negative"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,2500,0,-90\n", 2, "altitude 2500 m is above 2000 m", id="altitude-high"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0,-90\n3,0.04,52.4,16.9,40,0,-90\n", 3,
                 r"frames must be numbered 1, 2, 3, \.\.\. one row each", id="frame-numbers"),
    pytest.param("t.csv", CT + "1,0,52.4,16.9,40,0\n", 2, "6 fields, the header has 7", id="short-row"),
    pytest.param("seq.txt", "0.0,52.4064,16.9252,60.1\n0.04,52.4064,16.9252\n", 2,
                 "3 values; UP-COUNT-TRACK GPS rows have 4", id="upcount-columns"),
    pytest.param("seq.txt", "0.0,52.4064,16.9252,60.1\n0.04,52.4064,16.9252,60.1\n0.04,52.4064,16.9252,60.1\n", 3,
                 "the first column must be time in seconds, increasing strictly", id="upcount-time"),
    pytest.param("seq.txt", "0.0,52.4064,16.9252,0.0\n", 1, "altitude above ground must be positive",
                 id="upcount-altitude"),
    pytest.param("DJI.SRT", _srt(("16.9252, 52.4064, 18", "98.00"), ("16.9252, 52.4064, 18", "n/a")), 7,
                 r"height \(H\) is 'n/a', not a number", id="srt-non-numeric"),
    pytest.param("DJI.SRT", _srt(("16.9252, 52.4064, 18", "98.00")) + "2\n00:00:00,033 --> 00:00:00,066\nH 98m\n", 6,
                 r"subtitle block 2 has no GPS", id="srt-missing-gps"),
    pytest.param("DJI.SRT", _srt(("16.9252, 52.4064, 18", "98.00"), ("16.9252, 52.4064, 18", "0.00")), 6,
                 "altitude 0 m: altitude above ground must be positive", id="srt-altitude"),
    pytest.param("DJI.SRT", _srt(("16.9252, 52.4064, 18", "98.00")) + _srt(("16.9252, 52.4064, 18", "98.00")), 6,
                 "time 0 s does not come after 0 s", id="srt-time"),
    pytest.param("DJI.SRT", _srt(("16.9252, 95.5, 18", "98.00")), 2, "latitude 95.5 is outside", id="srt-latitude"),
    pytest.param("f.csv", "time(millisecond),latitude,longitude,isVideo\n0,52.4,16.9,1\n", 1,
                 "no 'height_above_takeoff' column", id="airdata-missing-column"),
    pytest.param("f.csv", AIRDATA + "0,52.4,16.9,10,0\n100,52.4,16.9,x,1\n", 3,
                 r"'height_above_takeoff\(feet\)' is 'x', not a number", id="airdata-non-numeric"),
    pytest.param("f.csv", AIRDATA + "0,52.4,16.9,10,0\n100,52.4,16.9,10,0\n", None, "isVideo is never 1",
                 id="airdata-no-video"),
    pytest.param("f.csv", AIRDATA + "0,52.4,16.9,10,0\n0,52.4,16.9,10,1\n", 3, "does not come after",
                 id="airdata-time"),
    pytest.param("f.csv", READER + "2024/08/07 12:34:20.0,52.4,16.9,60\nyesterday,52.4,16.9,60\n", 3,
                 "custom.updatetime is 'yesterday', not a date-time", id="flightreader-date"),
    pytest.param("f.csv", "CUSTOM.updateTime,OSD.latitude,OSD.longitude,OSD.height\n2024/08/07 12:34:20,52.4,16.9,60\n",
                 1, "the height column names no known unit", id="flightreader-unit"),
]


@pytest.mark.parametrize("name, text, line, problem", CASES)
def test_bad_files_are_refused_naming_file_and_line(tmp_path: Path, name: str, text: str, line: int | None,
                                                   problem: str) -> None:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    where = re.escape(str(path)) + (f":{line}" if line is not None else "")
    with pytest.raises(InputError, match=f"^{where}: .*{problem}") as err:
        read_telemetry(path)
    assert err.value.line == line


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "nope.SRT")) + ": no such telemetry file"):
        read_telemetry(tmp_path / "nope.SRT")


def test_an_unknown_forced_format_lists_the_known_ones() -> None:
    with pytest.raises(InputError, match="unknown telemetry format 'gpx'; known: auto, crowdtrack, upcount, srt"):
        read_telemetry(FIXTURES / "upcount_gps.txt", fmt="gpx")


def test_a_forced_format_that_does_not_fit_is_refused() -> None:
    with pytest.raises(InputError, match="no subtitle timecodes"):
        read_telemetry(FIXTURES / "upcount_gps.txt", fmt="srt")


def test_align_refusals_name_the_file(tmp_path: Path) -> None:
    upcount = read_telemetry(FIXTURES / "upcount_gps.txt")
    where = re.escape(str(FIXTURES / "upcount_gps.txt"))
    with pytest.raises(InputError, match=f"^{where}: the file has no heading .*pass --heading"):
        align(upcount, 5, 30.0)
    with pytest.raises(InputError, match=f"^{where}: 5 rows for 6 frames"):
        align(upcount, 6, 30.0, heading_deg=0.0)
    mini2 = read_telemetry(FIXTURES / "dji_mini2.srt")
    with pytest.raises(InputError, match=r"telemetry covers 0\.0-0\.1 s, the video 0\.0-1\.0 s; use "
                                         r"--telemetry-offset or check the file"):
        align(mini2, 31, 30.0, heading_deg=0.0)


def test_flight_log_altitudes_are_checked_where_the_video_uses_them(tmp_path: Path) -> None:
    path = tmp_path / "f.csv"
    path.write_text(AIRDATA + "0,52.4,16.9,0.0,0\n100,52.4,16.9,3.0,0\n200,52.4,16.9,197,1\n300,52.4,16.9,197,1\n"
                    "400,52.4,16.9,-1.0,0\n")
    tel = read_telemetry(path)  # on the ground before and after: no error yet
    assert align(tel, 2, 10.0, heading_deg=0.0).alt_m.tolist() == pytest.approx([60.0456] * 2)
    with pytest.raises(InputError, match=re.escape(str(path)) + r":6: altitude -0.3048 m"):
        align(tel, 3, 10.0, heading_deg=0.0)  # frame 3 at 0.2 s reads the row at 0.2 s (-1 ft)
    assert align(tel, 2, 10.0, heading_deg=0.0, offset_s=-0.05).alt_m[0] == pytest.approx(30.48)  # 3 ft .. 197 ft
    with pytest.raises(InputError, match=re.escape(str(path)) + r":2: altitude 0 m"):
        align(tel, 2, 10.0, heading_deg=0.0, offset_s=-0.15)  # halfway between 0 ft and 3 ft: both are read


def test_read_altitudes_keeps_its_behaviour(tmp_path: Path) -> None:
    path = tmp_path / "telemetry.csv"
    path.write_text("frame,time_s,lat,lon,alt_m\n1,0,0,0,50\n2,0.04,0,0,51\n3,0.08,0,0,52\n")
    assert read_altitudes(path).tolist() == [50.0, 51.0, 52.0]
    assert read_altitudes(path, 2).tolist() == [50.0, 51.0, 52.0]  # more rows than frames are fine
    with pytest.raises(InputError, match="3 rows for 4 frames"):
        read_altitudes(path, 4)
    path.write_text("frame,time_s,lat,lon,alt_m\n1,0,0,0,50\n2,0.04,0,0,-3\n")
    with pytest.raises(InputError, match=r":3: altitude must be a positive number of metres, got -3.0"):
        read_altitudes(path)
    path.write_text("frame,time_s\n1,0\n")
    with pytest.raises(InputError, match=r"no 'alt_m' column \(expected crowdtrack's"):
        read_altitudes(path)
    path.write_text("frame,alt_m\n1,abc\n")
    with pytest.raises(InputError, match="not numbers"):
        read_altitudes(path)
    path.write_text("frame,alt_m\n1,40,7\n")
    with pytest.raises(InputError, match=r":2: not numbers \(3 fields, the header has 2\)"):
        read_altitudes(path)
    path.write_text("frame,alt_m\n2,40\n")
    with pytest.raises(InputError, match=r"frames must be numbered 1, 2, 3"):
        read_altitudes(path)
    with pytest.raises(InputError, match="no such telemetry file"):
        read_altitudes(tmp_path / "nope.csv")
    with pytest.raises(InputError, match=r"alt.txt:3: altitude must be a positive number of metres, got nan"):
        check_altitudes("alt.txt", np.array([1.0, np.nan]), first_line=2)


def test_a_nan_in_the_first_row_of_a_gps_file_is_reported_at_its_line(tmp_path: Path) -> None:
    gps = tmp_path / "0035.txt"
    gps.write_text("0.0, nan, 16.9252, 50.0\n0.04, 52.4064, 16.9252, 50.0\n")
    with pytest.raises(InputError, match=r"0035.txt:1: latitude is NaN"):
        read_telemetry(gps)
