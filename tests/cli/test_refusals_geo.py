"""Inputs that used to make a wrong map silently (people on another continent, a fisheye read as a pinhole,
a glitched GPS row, lines nowhere near the flight, ...): each refused in one line with exit code 2,
naming the file (and row) or option, before anything is written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.io.telemetry import check_flight_speed, read_telemetry
from tests.cli import bad_inputs as b
from tests.cli.bad_inputs import World, refused
from tests.cli.test_bad_inputs import run_in_process


def geo(w: World, t: Path, *extra: str, tracks: Path | None = None, telemetry: Path | None = None,
        camera: Path | None = None) -> list[str]:
    """``crowdtrack geo`` of the world's tracks into ``t / "map"`` (checked not to exist afterwards)."""
    return ["geo", str(tracks or w.gt_txt), "--telemetry", str(telemetry or w.telemetry), "--camera",
            str(camera or w.camera), "--out", str(t / "map"), "--no-report", "--fps", "25", *extra]


def geo_refused(w: World, t: Path, capfd: pytest.CaptureFixture[str], names: tuple[str, ...], *extra: str,
                **kw: Path) -> str:
    line = refused(run_in_process(geo(w, t, *extra, **kw), capfd), *names)
    assert not (t / "map").exists(), "nothing is written before the refusal"
    return line


def track_refused(argv: list[str], t: Path, capfd: pytest.CaptureFixture[str], *names: str) -> str:
    line = refused(run_in_process(["track", *argv, "--out", str(t / "run"), "--no-report"], capfd), *names)
    assert not (t / "run").exists(), "nothing is written before the refusal"
    return line


def camera(t: Path, doc: dict, name: str = "cam.json") -> Path:
    path = t / name
    path.write_text(json.dumps(doc))
    return path


def telemetry_csv(w: World, t: Path, row: int, column: str, value: str) -> Path:
    """The world's telemetry with one cell changed (``row``: 1-based data row)."""
    return Path(b.telemetry_with(w, t, row=row, column=column, value=value))


def srt(t: Path, *, lat: tuple[float, ...] = (), pitch: tuple[float, ...] = (), yaw: tuple[float, ...] = (),
        dates: tuple[str, ...] = (), blocks: int = 6) -> Path:
    """A DJI bracket-layout SRT of ``blocks`` blocks at 25 a second over the world's clip, with the given
    values replacing the first ones of their field."""
    text = []
    for i in range(blocks):
        start, end = i * 40, (i + 1) * 40
        date = dates[i] if i < len(dates) else f"2025-02-11 09:15:02.{i * 40:03d}"
        la = lat[i] if i < len(lat) else 52.4064 + i * 1e-6
        pi = pitch[i] if i < len(pitch) else -90.0
        ya = yaw[i] if i < len(yaw) else 10.0
        text.append(f"{i + 1}\n00:00:00,{start:03d} --> 00:00:00,{end:03d}\n<font size=\"28\">FrameCnt: {i + 1}, "
                    f"DiffTime: 40ms\n{date}\n[iso: 100] [focal_len: 24.00] [latitude: {la:.6f}] [longitude: "
                    f"16.925200] [rel_alt: 30.000 abs_alt: 100.000] [gb_yaw: {ya} gb_pitch: {pi} gb_roll: 0.0] "
                    "</font>\n")
    path = t / "DJI_0001.SRT"
    path.write_text("\n".join(text))
    return path


def test_the_world_still_maps(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    out = run_in_process(geo(world, tmp_path), capfd)
    assert out.code == 0, out.stderr
    assert (tmp_path / "map" / "geo_summary.json").is_file()
    out = run_in_process(geo(world, tmp_path, "--overwrite", telemetry=srt(tmp_path)), capfd)
    assert out.code == 0, out.stderr


# ---- 1: a camera file's origin far from the flight -----------------------------------------------------------


def test_camera_origin_far_from_the_flight_is_refused(world: World, tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    far = camera(tmp_path, {"width": 320, "height": 180, "hfov_deg": 69.0,
                            "origin": {"lat": -33.0, "lon": 151.0, "ground_height_m": 0}})
    assert "km from the nearest telemetry position" in geo_refused(world, tmp_path, capfd, ("cam.json", "origin"),
                                                                   camera=far)


# ---- 2-4: the camera file's model, focal lengths, principal point, ground height, pixel convention ----------


@pytest.mark.parametrize(("doc", "names"), [
    ({"model": "fisheye", "width": 320, "height": 180, "hfov_deg": 69.0}, ("model", "fisheye")),
    ({"width": 320, "height": 180, "focal_mm": 4.49, "sensor_width_mm": 6.17, "hfov_deg": 20}, ("focal_mm",)),
    ({"width": 320, "height": 180, "hfov_deg": 69, "fx": 10}, ("hfov_deg", "fx")),
    ({"width": 320, "height": 180, "hfov_deg": 69, "focal_mm": 4.49}, ("focal_mm", "sensor_width_mm")),
    ({"width": 320, "height": 180, "hfov_deg": 69, "cx": 100}, ("cx", "fx")),
    ({"width": 320, "height": 180, "fx": 232.8, "cx": 5000, "cy": 90}, ("cx", "principal point")),
    ({"width": 320, "height": 180, "fx": 232.8, "cx": 160, "cy": -1}, ("cy",)),
    ({"width": 320, "height": 180, "hfov_deg": 69.0, "origin": {"lat": 52.4064, "lon": 16.9252,
                                                                "ground_height_m": 1e9}}, ("ground_height_m",)),
    ({"width": 320, "height": 180, "hfov_deg": 69.0, "origin": {"lat": 52.4064, "lon": 16.9252, "alt": 3}},
     ("origin", "alt")),
    ({"width": 320, "height": 180, "hfov_deg": 69.0, "pixel_convention": "centre of pixel 0 is 0"},
     ("pixel_convention",)),
], ids=["fisheye", "lens-vs-hfov", "fx-vs-hfov", "focal-without-sensor", "cx-without-fx", "cx-outside",
        "cy-outside", "ground-height-1e9", "origin-unknown-key", "pixel-convention"])
def test_camera_file_contradictions_are_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                doc: dict, names: tuple[str, ...]) -> None:
    geo_refused(world, tmp_path, capfd, ("cam.json", *names), camera=camera(tmp_path, doc))


def test_agreeing_focal_lengths_are_accepted(world: World, tmp_path: Path,
                                             capfd: pytest.CaptureFixture[str]) -> None:
    doc = json.loads(world.camera.read_text())  # crowdtrack sim's: fx and hfov_deg, which agree
    doc["hfov_deg"] = round(doc["hfov_deg"], 1)
    assert run_in_process(geo(world, tmp_path, camera=camera(tmp_path, doc)), capfd).code == 0


# ---- 5, 6: the file's gimbal pitch, its heading, and --heading ---------------------------------------------


@pytest.mark.parametrize("value", ["-1e300", "0", "90"])
def test_telemetry_pitch_out_of_range_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                 value: str) -> None:
    tel = telemetry_csv(world, tmp_path, 2, "gimbal_pitch_deg", value)
    assert "gimbal pitch" in geo_refused(world, tmp_path, capfd, (f"{tel.name}:3",), telemetry=tel)


def test_srt_pitch_above_the_horizon_is_refused(world: World, tmp_path: Path,
                                                capfd: pytest.CaptureFixture[str]) -> None:
    tel = srt(tmp_path, pitch=(-90.0, 45.0))
    assert "gimbal pitch 45" in geo_refused(world, tmp_path, capfd, ("DJI_0001.SRT:",), telemetry=tel)


def test_telemetry_heading_1e300_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    tel = telemetry_csv(world, tmp_path, 2, "heading_deg", "1e300")
    geo_refused(world, tmp_path, capfd, (f"{tel.name}:3", "heading"), telemetry=tel)
    geo_refused(world, tmp_path, capfd, ("DJI_0001.SRT:", "heading"), telemetry=srt(tmp_path, yaw=(10.0, 1e300)))


def test_heading_option_1e300_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    geo_refused(world, tmp_path, capfd, ("--heading",), "--heading", "1e300")
    track_refused([str(world.video), "--telemetry", str(world.telemetry), "--heading", "1e300"], tmp_path, capfd,
                  "--heading")


# ---- 7: --frames and summary.json's frames and source_fps -------------------------------------------------


def test_frames_short_of_the_tracks_is_refused(world: World, tmp_path: Path,
                                               capfd: pytest.CaptureFixture[str]) -> None:
    geo_refused(world, tmp_path, capfd, ("--frames", "frame 5"), "--frames", "3")


@pytest.mark.parametrize(("summary", "names"), [
    ({"frames": 3}, ("summary.json", "3 frames")),
    ({"frames": -3}, ("summary.json", "frames")),
    ({"frames": "fast"}, ("summary.json", "frames")),
    ({"source_fps": -5}, ("summary.json", "source_fps")),
    ({"source_fps": "fast"}, ("summary.json", "source_fps")),
], ids=["frames-short", "frames-negative", "frames-text", "fps-negative", "fps-text"])
def test_bad_summary_json_beside_the_tracks_is_refused(world: World, tmp_path: Path,
                                                       capfd: pytest.CaptureFixture[str], summary: dict,
                                                       names: tuple[str, ...]) -> None:
    tracks = tmp_path / "run" / "tracks.txt"
    tracks.parent.mkdir()
    shutil.copy(world.gt_txt, tracks)
    (tracks.parent / "summary.json").write_text(json.dumps({"source_fps": 25, **summary}))
    argv = [a for a in geo(world, tmp_path, tracks=tracks) if a not in ("--fps", "25")]
    line = refused(run_in_process(argv, capfd), *names)
    assert not (tmp_path / "map").exists(), line


# ---- 8: a position jump between rows --------------------------------------------------------------------------


def test_telemetry_position_jump_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    tel = telemetry_csv(world, tmp_path, 3, "lat", "10.0")
    assert "m/s" in geo_refused(world, tmp_path, capfd, (f"{tel.name}:4", "jumps"), telemetry=tel)
    geo_refused(world, tmp_path, capfd, ("DJI_0001.SRT:", "jumps"), telemetry=srt(tmp_path, lat=(52.4064, 10.0)))


@pytest.mark.parametrize("name", sorted(p.name for p in b.TELEMETRY_FIXTURES.iterdir()))
def test_real_telemetry_fixtures_pass_the_speed_check(name: str) -> None:
    tel = read_telemetry(b.TELEMETRY_FIXTURES / name)
    fps = 25.0
    frames = len(tel) if tel.dialect in ("crowdtrack-csv", "upcount-gps") else int(tel.time_s[-1] * fps) + 1
    check_flight_speed(tel, frames, fps)


def test_a_coarse_srt_stepping_a_grid_cell_a_block_passes_the_speed_check() -> None:
    from crowdtrack.io.telemetry import Telemetry

    n = 60  # 1e-4 degrees (11 m) at 30 blocks a second: 330 m/s between rows, 5 m/s over the flight
    t = np.arange(n) / 30.0
    lat = 52.4 + np.round(t * 5 / 111_000, 4)
    tel = Telemetry(Path("DJI.SRT"), "dji-srt-comma", t, lat, np.full(n, 16.9), np.full(n, 50.0), None, None, None,
                    None, None, np.arange(1, n + 1), 1e-4)
    check_flight_speed(tel, n, 30.0)


# ---- 9: counting lines far from the flight, GeoJSON written [lat, lon] ---------------------------------------


def test_geojson_lines_written_lat_lon_are_refused(world: World, tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    lines = tmp_path / "lines.geojson"
    lines.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {"name": "gate"},
        "geometry": {"type": "LineString", "coordinates": [[52.4065, 16.9251], [52.4065, 16.9254]]}}]}))
    assert "swapped" in geo_refused(world, tmp_path, capfd, ("lines.geojson", "gate"), "--lines", str(lines))


def test_yaml_line_15000_km_away_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    lines = tmp_path / "lines.yaml"
    lines.write_text("lines:\n  - name: far\n    points: [[-33.0, 151.0], [-33.0, 151.001]]\n")
    assert "km from the flight" in geo_refused(world, tmp_path, capfd, ("lines.yaml", "far"), "--lines", str(lines))
    track_refused([str(world.video), "--telemetry", str(world.telemetry), "--lines", str(lines)], tmp_path, capfd,
                  "lines.yaml", "far")


# ---- 10: a camera.json beside the source that is not a file ------------------------------------------------


@pytest.mark.parametrize("kind", ["folder", "dangling-link"])
def test_camera_json_beside_the_source_that_is_not_a_file_is_refused(world: World, tmp_path: Path,
                                                                    capfd: pytest.CaptureFixture[str],
                                                                    kind: str) -> None:
    clip = tmp_path / "c16"
    clip.mkdir()
    shutil.copy(world.video, clip)
    shutil.copy(world.telemetry, clip)
    if kind == "folder":
        (clip / "camera.json").mkdir()
    else:
        (clip / "camera.json").symlink_to(clip / "nowhere.json")
    track_refused([str(clip / "tiny.mp4"), "--telemetry", str(clip / "telemetry.csv")], tmp_path, capfd,
                  "camera.json", "not a camera file")


def test_camera_json_beside_the_source_far_from_the_flight_is_refused(world: World, tmp_path: Path,
                                                                     capfd: pytest.CaptureFixture[str]) -> None:
    clip = tmp_path / "c16"
    clip.mkdir()
    shutil.copy(world.video, clip)
    shutil.copy(world.telemetry, clip)
    camera(clip, {"width": 320, "height": 180, "hfov_deg": 69.0, "origin": {"lat": -33.0, "lon": 151.0}},
           "camera.json")
    track_refused([str(clip / "tiny.mp4"), "--telemetry", str(clip / "telemetry.csv")], tmp_path, capfd,
                  "camera.json", "origin")


# ---- 11: contradictory altitude options --------------------------------------------------------------------


@pytest.mark.parametrize(("extra", "option"), [
    (("--telemetry", "TEL", "--altitude", "80"), "--altitude"),
    (("--preset", "dronecrowd", "--altitude", "30"), "--preset"),
    (("--telemetry", "TEL", "--preset", "dronecrowd"), "--preset"),
], ids=["altitude-and-telemetry", "preset-and-altitude", "preset-and-telemetry"])
def test_contradictory_altitude_options_are_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                    extra: tuple[str, ...], option: str) -> None:
    argv = [str(world.video), *(str(world.telemetry) if a == "TEL" else a for a in extra)]
    track_refused(argv, tmp_path, capfd, option)


# ---- 12: an invalid date on a later SRT block -----------------------------------------------------------------


@pytest.mark.parametrize("date", ["2025-13-11 09:15:02.040", "2025-02-30 09:15:02.040", "2025-02-11 25:15:02.040"])
def test_srt_invalid_date_on_a_later_block_is_refused(world: World, tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str], date: str) -> None:
    tel = srt(tmp_path, dates=("2025-02-11 09:15:02.000", "2025-02-11 09:15:02.040", "2025-02-11 09:15:02.080",
                               date))
    assert "not a valid date-time" in geo_refused(world, tmp_path, capfd, ("DJI_0001.SRT:",), telemetry=tel)


# ---- 13: --tile-url --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("url", ["not a url {z}", "https://tile.example.org/{z}/{x}.png", "file:///{z}/{x}/{y}.png"])
def test_bad_tile_url_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str], url: str) -> None:
    geo_refused(world, tmp_path, capfd, ("--tile-url",), "--tile-url", url)


def test_good_tile_url_is_accepted(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    out = run_in_process(geo(world, tmp_path, "--tile-url", "https://tile.openstreetmap.org/{z}/{x}/{y}.png"), capfd)
    assert out.code == 0, out.stderr
