"""``crowdtrack geo`` end to end on a ``crowdtrack sim`` clip with telemetry: the true tracks land on
the simulator's ground truth, every file is written, and bad input gets one clear error."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.jobs.georeference import GeoOptions, georeference_files, video_facts
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny preset: 60 frames of a drone flying and turning over 40 people."""
    config, base = load_preset("tiny")
    return simulate_clip(config, 3, tmp_path_factory.mktemp("geo"), base)


def ground_truth(clip: Path) -> dict[tuple[int, int], tuple[float, float]]:
    with open(clip / "ground.csv") as fh:
        return {(int(r["frame"]), int(r["id"])): (float(r["east_m"]), float(r["north_m"])) for r in csv.DictReader(fh)}


def test_the_true_tracks_land_on_the_simulated_ground_truth(clip: Path) -> None:
    gt = clip / "gt" / "gt.txt"
    facts = video_facts(gt, clip / "telemetry.csv")
    assert (facts.fps, facts.num_frames, facts.width, facts.height) == (25.0, 60, 320, 180)
    geo = georeference_files(gt, clip / "telemetry.csv", clip / "camera.json", facts, GeoOptions())
    truth = ground_truth(clip)
    want = np.array([truth[(f, i)] for f, i in zip(geo.tracks.frame.tolist(), geo.tracks.track_id.tolist(),
                                                   strict=True)])
    assert len(want) == len(truth) > 500
    assert np.abs(np.column_stack([geo.tracks.east_m, geo.tracks.north_m]) - want).max() < 1e-6
    assert geo.assumed == ("roll_deg", "start_utc") and geo.telemetry_dialect == "crowdtrack-csv"


def test_geo_writes_every_file(clip: Path, tmp_path: Path) -> None:
    lines = tmp_path / "lines.yaml"
    with open(clip / "ground.csv") as fh:
        rows = list(csv.DictReader(fh))
    lat = np.median([float(r["lat"]) for r in rows])
    lon = np.array([float(r["lon"]) for r in rows])
    lines.write_text(f"lines:\n  - name: middle\n    points: [[{lat - 0.00005}, {np.median(lon)}], "
                     f"[{lat + 0.00005}, {np.median(lon)}]]\n"
                     f"zones:\n  - name: all\n    points: [[{lat - 0.01}, {lon.min() - 0.01}], "
                     f"[{lat - 0.01}, {lon.max() + 0.01}], [{lat + 0.01}, {lon.max() + 0.01}], "
                     f"[{lat + 0.01}, {lon.min() - 0.01}]]\n")
    out = tmp_path / "out"
    png = tmp_path / "ortho.png"
    import cv2

    cv2.imwrite(str(png), np.full((8, 8, 3), 128, np.uint8))
    result = CliRunner().invoke(app, ["geo", str(clip / "gt" / "gt.txt"), "--telemetry", str(clip / "telemetry.csv"),
                                      "--camera", str(clip / "camera.json"), "--out", str(out), "--lines", str(lines),
                                      "--video", str(clip / "tiny.mp4"), "--start-utc", "2026-05-01T10:00:00Z",
                                      "--raster", str(png), "--raster-bounds", f"{lat - 1e-3},{lon.min()},{lat + 1e-3},"
                                                                               f"{lon.max()}"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "geo_summary.json").read_text())
    assert summary["assumed"] == ["roll_deg"]
    assert set(summary["files"]) == {"tracks.geojson", "tracks.csv", "drone.geojson", "density.geojson",
                                     "lines_zones.geojson", "report.html"}
    assert summary["unique_count"] == len({i for _, i in ground_truth(clip)})
    (middle,) = summary["lines"]
    assert middle["in"] + middle["out"] > 0 and middle["observed_fraction"] > 0.5
    assert sum(middle["bin_in"]) == middle["in"] and len(middle["bin_in"]) == 1  # 60 frames: one 10 s bin
    assert sum(summary["speed_mps"]["histogram_points"]) == summary["points"]
    (zone,) = summary["zones"]
    assert zone["unique_visitors"] == summary["unique_count"]
    collection = json.loads((out / "tracks.geojson").read_text())
    assert collection["crowdtrack"]["assumed"] == ["roll_deg"]  # the file says what it assumed
    points = collection["features"]
    assert points[0]["properties"]["time"] == "2026-05-01T10:00:00.000Z"
    assert (out / "video.mp4").stat().st_size > 1000
    page = (out / "report.html").read_text()
    assert "report-data" in page and "data:image/png;base64," in page


def test_points_can_be_put_at_another_height(clip: Path) -> None:
    """Feet instead of heads (--head-height 0): every point moves out from nadir by H / (H - 1.7)."""
    gt, tel, cam = clip / "gt" / "gt.txt", clip / "telemetry.csv", clip / "camera.json"
    facts = video_facts(gt, tel)
    heads = georeference_files(gt, tel, cam, facts, GeoOptions())
    feet = georeference_files(gt, tel, cam, facts, GeoOptions(head_height_m=0.0))
    i = heads.tracks.frame - 1
    nadir = np.column_stack([heads.poses.east_m[i], heads.poses.north_m[i]])
    out_heads = np.column_stack([heads.tracks.east_m, heads.tracks.north_m]) - nadir
    out_feet = np.column_stack([feet.tracks.east_m, feet.tracks.north_m]) - nadir
    ratio = (heads.poses.alt_m[i] / (heads.poses.alt_m[i] - 1.7))[:, None]
    np.testing.assert_allclose(out_feet, out_heads * ratio, atol=1e-9)


def test_bad_input_gets_one_clear_error(clip: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    gt, tel, cam = (str(p) for p in (clip / "gt" / "gt.txt", clip / "telemetry.csv", clip / "camera.json"))
    short = tmp_path / "short.csv"
    short.write_text("".join((clip / "telemetry.csv").read_text().splitlines(keepends=True)[:21]))
    wrong = runner.invoke(app, ["geo", gt, "--telemetry", str(short), "--camera", cam, "--out", str(tmp_path / "o"),
                                "--fps", "25"])
    assert wrong.exit_code == 2 and "short.csv" in wrong.output and "20 rows for 60 frames" in wrong.output
    no_camera = runner.invoke(app, ["geo", gt, "--telemetry", tel, "--out", str(tmp_path / "o")])
    assert no_camera.exit_code == 2 and "--camera" in no_camera.output
    (tmp_path / "t.txt").write_text((clip / "gt" / "gt.txt").read_text())
    no_fps = runner.invoke(app, ["geo", str(tmp_path / "t.txt"), "--telemetry", str(short), "--camera", cam,
                                 "--out", str(tmp_path / "o")])
    assert no_fps.exit_code == 2 and "--fps" in no_fps.output
    bad_time = runner.invoke(app, ["geo", gt, "--telemetry", tel, "--camera", cam, "--out", str(tmp_path / "o"),
                                   "--start-utc", "yesterday"])
    assert bad_time.exit_code == 2 and "ISO 8601" in bad_time.output


def srt_of(clip: Path, path: Path) -> Path:
    """The clip's telemetry as a DJI subtitle file (bracket layout with gimbal angles, DJI's rounding)."""
    with open(clip / "telemetry.csv") as fh:
        rows = list(csv.DictReader(fh))
    blocks = []
    for k, r in enumerate(rows):
        t0, t1 = float(r["time_s"]), float(r["time_s"]) + 0.04
        stamp = [f"{int(t // 3600):02d}:{int(t // 60) % 60:02d}:{int(t) % 60:02d},{round(t * 1000) % 1000:03d}"
                 for t in (t0, t1)]
        yaw = (float(r["heading_deg"]) + 180) % 360 - 180  # DJI writes yaw in (-180, 180]
        blocks.append(f"{k + 1}\n{stamp[0]} --> {stamp[1]}\n<font size=\"28\">FrameCnt: {k + 1}, DiffTime: 40ms\n"
                      f"2026-05-01 10:00:{t0:06.3f}\n[iso: 100] [focal_len: 24.00] [latitude: {float(r['lat']):.6f}] "
                      f"[longitude: {float(r['lon']):.6f}] [rel_alt: {float(r['alt_m']):.3f} abs_alt: 99.000] "
                      f"[gb_yaw: {yaw:.1f} gb_pitch: {float(r['gimbal_pitch_deg']):.1f} gb_roll: 0.0] </font>\n")
    path.write_text("\n".join(blocks), encoding="utf-8")
    return path


def test_a_dji_subtitle_file_puts_the_tracks_on_the_ground_within_its_rounding(clip: Path, tmp_path: Path) -> None:
    """DJI rounds to 1e-6 degrees (0.11 m), 1 mm of height and 0.1 degree of yaw and pitch: the true
    tracks then land within the error those roundings allow."""
    srt = srt_of(clip, tmp_path / "DJI_0001.SRT")
    gt = clip / "gt" / "gt.txt"
    facts = video_facts(gt, clip / "telemetry.csv")
    geo = georeference_files(gt, srt, clip / "camera.json", facts, GeoOptions())
    assert geo.telemetry_dialect == "dji-srt-bracket" and "start_utc_zone" in geo.assumed
    assert geo.start_utc is not None and geo.start_utc.isoformat() == "2026-05-01T10:00:00+00:00"
    truth = ground_truth(clip)
    want = np.array([truth[(f, i)] for f, i in zip(geo.tracks.frame.tolist(), geo.tracks.track_id.tolist(),
                                                   strict=True)])
    got = np.column_stack([geo.tracks.east_m, geo.tracks.north_m])
    err = np.hypot(*(got - want).T)  # camera.json names the sim's origin, so no offset to remove
    # bound: half a 1e-6 degree step of GPS (0.06 m) + 0.05 degrees of yaw at 25 m and of pitch at 30 m
    # (0.02 m and 0.03 m); measured 0.04 m median, 0.07 m at most
    assert err.max() < 0.12


def test_the_trackers_altitudes_come_from_any_telemetry(clip: Path, tmp_path: Path) -> None:
    """crowdtrack's CSV keeps its old rules (a frame,alt_m file is enough; more rows than frames are
    fine, as a container's frame count is often a little off); a DJI subtitle is aligned by time."""
    from crowdtrack.jobs.georeference import telemetry_altitudes

    rows = (clip / "telemetry.csv").read_text().splitlines()
    want = np.array([float(r.split(",")[4]) for r in rows[1:]])
    np.testing.assert_array_equal(telemetry_altitudes(clip / "telemetry.csv", 50, 25.0), want)
    minimal = tmp_path / "alt.csv"
    minimal.write_text("frame,alt_m\n" + "".join(f"{k + 1},{a!r}\n" for k, a in enumerate(want.tolist())))
    np.testing.assert_array_equal(telemetry_altitudes(minimal, 60, 25.0), want)
    srt = srt_of(clip, tmp_path / "DJI_0001.SRT")
    np.testing.assert_allclose(telemetry_altitudes(srt, 60, 25.0), want, atol=5e-4)  # mm rounding
    np.testing.assert_allclose(telemetry_altitudes(srt, 0, 25.0), want, atol=5e-4)  # a live stream: all


def test_no_tracks_at_all_still_make_every_file(clip: Path, tmp_path: Path) -> None:
    empty = tmp_path / "tracks.txt"
    empty.write_text("")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["geo", str(empty), "--telemetry", str(clip / "telemetry.csv"), "--camera",
                                      str(clip / "camera.json"), "--out", str(out), "--fps", "25", "--frames", "60"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "geo_summary.json").read_text())
    assert summary["points"] == 0 and summary["unique_count"] == 0 and summary["count_per_frame"] == [0] * 60
    assert json.loads((out / "tracks.geojson").read_text())["features"] == []
    assert not list(out.glob("*.part"))


def test_the_counting_line_counts_what_the_true_ground_positions_cross(clip: Path, tmp_path: Path) -> None:
    """The line's counts from the tracks in pixels equal those of the simulator's own ground positions."""
    from crowdtrack.geo.georef import GroundTracks
    from crowdtrack.geo.lines import CountingLine, count_lines

    gt, tel, cam = clip / "gt" / "gt.txt", clip / "telemetry.csv", clip / "camera.json"
    geo = georeference_files(gt, tel, cam, video_facts(gt, tel), GeoOptions())
    truth = ground_truth(clip)
    t = geo.tracks
    en = np.array([truth[(f, i)] for f, i in zip(t.frame.tolist(), t.track_id.tolist(), strict=True)])
    true_tracks = GroundTracks(t.frame, t.track_id, en[:, 0], en[:, 1], t.lat, t.lon, t.score, t.fps, t.num_frames,
                               t.origin_lat, t.origin_lon, t.height_m)
    lat, lon = np.median(t.lat), np.median(t.lon)
    lines = [CountingLine("ns", (lat - 1e-4, lon), (lat + 1e-4, lon)), CountingLine("ew", (lat, lon - 1e-4),
                                                                                   (lat, lon + 1e-4))]
    got = count_lines(t, geo.poses, lines)
    want = count_lines(true_tracks, geo.poses, lines)
    assert [(c.in_total, c.out_total) for c in got] == [(c.in_total, c.out_total) for c in want]
    assert sum(c.in_total + c.out_total for c in got) > 0


def test_jittery_telemetry_is_flagged_by_the_walking_speed(clip: Path, tmp_path: Path) -> None:
    """GPS jitter of about 2 m moves the whole crowd with the drone's reported position each frame:
    people appear to rush about at several m/s, and the summary and the command say so."""
    gt, tel, cam = (str(p) for p in (clip / "gt" / "gt.txt", clip / "telemetry.csv", clip / "camera.json"))
    fine = CliRunner().invoke(app, ["geo", gt, "--telemetry", tel, "--camera", cam, "--out", str(tmp_path / "a"),
                                    "--no-report"])
    assert fine.exit_code == 0 and "warning" not in fine.output
    assert json.loads((tmp_path / "a" / "geo_summary.json").read_text())["warnings"] == []
    jittery = tmp_path / "jitter.csv"
    rows = (clip / "telemetry.csv").read_text().splitlines()
    rng = np.random.default_rng(1)
    out_rows = [rows[0]]
    for r in rows[1:]:
        v = r.split(",")
        v[2], v[3] = repr(float(v[2]) + rng.normal(0, 2e-5)), repr(float(v[3]) + rng.normal(0, 3e-5))  # ~2 m
        out_rows.append(",".join(v))
    jittery.write_text("\n".join(out_rows) + "\n")
    (tmp_path / "seqinfo.ini").write_text((clip / "seqinfo.ini").read_text())
    bad = CliRunner().invoke(app, ["geo", gt, "--telemetry", str(jittery), "--camera", cam, "--out",
                                   str(tmp_path / "b"), "--no-report"])
    assert bad.exit_code == 0 and "median ground speed" in bad.output
