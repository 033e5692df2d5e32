"""The online system end to end: ``crowdtrack track`` on simulated clips, its sources and outputs."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.errors import InputError
from crowdtrack.io.mot import read_mot
from crowdtrack.io.source import FrameSource, _LatestFrame, open_source
from crowdtrack.io.telemetry import read_altitudes
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo preset, 30 frames: a slowly moving drone over a crowd, with video, frames and telemetry."""
    from dataclasses import replace

    config, base = load_preset("demo")
    return simulate_clip(replace(config, frames=30), 4, tmp_path_factory.mktemp("clip"), base, images=True)


def test_track_writes_tracks_summary_and_video(clip: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["track", str(clip / "demo.mp4"), "--telemetry", str(clip / "telemetry.csv"),
                                      "--out", str(out), "--video", "--set", "confirmation.min_hits=10"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] and summary["frames"] == 30 and len(summary["count_per_frame"]) == 30
    assert set(summary["ms_per_frame"]) == {"decode", "localise", "cmc", "track", "write"}
    assert summary["settings"]["tracker"]["classify"] and summary["settings"]["tracker"]["ddcf"]
    assert summary["cmc_failures"] == 0
    tracks = read_mot(out / "tracks.txt")
    assert summary["unique_count"] == len(np.unique(tracks.id)) > 5
    assert np.bincount(tracks.frame, minlength=31)[1:].tolist() == summary["count_per_frame"]
    capture = cv2.VideoCapture(str(out / "tracks.mp4"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 30
    capture.release()
    # the clip's camera.json sits beside the video: the tracks are put on the map as well
    assert summary["frame_size"] == [960, 540] and summary["source_fps"] == 25.0
    geo = json.loads((out / "geo_summary.json").read_text())
    assert geo["unique_count"] == summary["unique_count"] and geo["points"] == len(tracks)
    assert {"tracks.geojson", "report.html"} <= set(geo["files"]) and (out / "video.mp4").is_file()


def test_without_a_camera_the_tracks_are_not_mapped_and_it_says_so(clip: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copy(clip / "telemetry.csv", tmp_path / "telemetry.csv")
    (tmp_path / "frames").mkdir()
    for jpg in sorted((clip / "img1").glob("*.jpg"))[:12]:
        shutil.copy(jpg, tmp_path / "frames" / jpg.name)
    short = tmp_path / "t.csv"
    short.write_text("".join((clip / "telemetry.csv").read_text().splitlines(keepends=True)[:13]))
    result = CliRunner().invoke(app, ["track", str(tmp_path / "frames"), "--telemetry", str(short), "--out",
                                      str(tmp_path / "out"), "--set", "confirmation.min_hits=5"])
    assert result.exit_code == 0, result.output
    assert "will not be put on the map" in result.output and not (tmp_path / "out" / "report.html").exists()
    assert (tmp_path / "out" / "tracks.txt").is_file()


def test_every_module_can_be_switched_off(clip: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["track", str(clip / "img1"), "--out", str(out), "--no-cmc", "--no-alt",
                                      "--no-cls", "--no-ddcf", "--tracker", "paper"])
    assert result.exit_code == 0, result.output
    settings = json.loads((out / "summary.json").read_text())["settings"]
    assert not settings["cmc"] and not settings["tracker"]["classify"] and not settings["tracker"]["ddcf"]
    assert not settings["tracker"]["gate"]["altitude"] and settings["classifier"] is None


def test_bad_sources_and_telemetry_get_one_clear_error(clip: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    missing = runner.invoke(app, ["track", str(tmp_path / "nope.mp4"), "--out", str(tmp_path / "o")])
    assert missing.exit_code == 2 and "no such video file" in missing.output
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    junk = runner.invoke(app, ["track", str(tmp_path / "junk.mp4"), "--out", str(tmp_path / "o")])
    assert junk.exit_code == 2 and "not a readable video" in junk.output
    (tmp_path / "empty").mkdir()
    empty = runner.invoke(app, ["track", str(tmp_path / "empty"), "--out", str(tmp_path / "o")])
    assert empty.exit_code == 2 and "no frames" in empty.output
    short = tmp_path / "short.csv"
    short.write_text("".join((clip / "telemetry.csv").read_text().splitlines(keepends=True)[:11]))
    wrong = runner.invoke(app, ["track", str(clip / "demo.mp4"), "--telemetry", str(short), "--out",
                                str(tmp_path / "o")])
    assert wrong.exit_code == 2 and "10 rows for 30 frames" in wrong.output
    no_weights = runner.invoke(app, ["track", str(clip / "demo.mp4"), "--weights", str(tmp_path), "--out",
                                     str(tmp_path / "o")])
    assert no_weights.exit_code == 2 and "neither dot-lite.pt" in no_weights.output
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,time_s,lat,lon,alt_m\n1,0,0,0,50\n2,0.04,0,0,-3\n")
    with pytest.raises(InputError, match="positive"):
        read_altitudes(bad)


def test_a_frame_folder_is_read_in_frame_order(tmp_path: Path) -> None:
    for n in (10, 2, 1, 3, 4, 5, 6, 7, 8, 9):  # img_10 sorts by its number, not before img_2 by its name
        cv2.imwrite(str(tmp_path / f"img_{n}.png"), np.full((4, 6, 3), n, np.uint8))
    source = open_source(tmp_path)
    assert source.frame_count == 10
    assert [(i, int(rgb[0, 0, 0])) for i, rgb in source] == [(n, n) for n in range(1, 11)]


@pytest.mark.parametrize("suffix", [".mp4", ".mov"])
def test_h265_video_is_read_like_any_other(tmp_path: Path, suffix: str) -> None:
    """DJI drones record H.265 (HEVC) in MP4 or MOV: 12 frames of a drifting texture, encoded with
    libx265 by PyAV, come back in order, in RGB, within a few grey levels of what was encoded (4.2
    on average here, most of it the 4:2:0 chroma; the channels swapped would be 24)."""
    import av

    rng = np.random.default_rng(5)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (160, 256, 3)).astype(np.uint8), (0, 0), 3.0)
    frames = [np.roll(texture, 2 * k, axis=1)[:96, :160].copy() for k in range(12)]
    frames = [cv2.normalize(f, None, 0, 255, cv2.NORM_MINMAX) for f in frames]
    path = tmp_path / f"dji{suffix}"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx265", rate=25, options={"crf": "12", "x265-params": "log-level=none"})
        stream.width, stream.height, stream.pix_fmt = 160, 96, "yuv420p"
        for rgb in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
        container.mux(stream.encode())
    source = open_source(path)
    got = list(source)
    assert [i for i, _ in got] == list(range(1, 13)) and source.fps == pytest.approx(25.0)
    error = [np.abs(rgb.astype(float) - want).mean() for (_, rgb), want in zip(got, frames, strict=True)]
    assert max(error) < 6.0, error


def test_a_real_udp_stream_is_read_live_and_ends_when_it_goes_silent() -> None:
    """A ground station's relay, for real: PyAV sends 75 frames of H.264 in MPEG-TS over UDP to
    localhost at 25 fps; the stream source reads them in order and ends once the stream has been
    silent for its timeout (a frame's grey level is its number times 3)."""
    import socket

    import av

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free port
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"udp://127.0.0.1:{port}"

    def send() -> None:
        time.sleep(0.5)  # the receiver is listening by then
        with av.open(f"{url}?pkt_size=1316", "w", format="mpegts") as container:
            stream = container.add_stream("libx264", rate=25, options={"g": "5", "tune": "zerolatency",
                                                                      "preset": "ultrafast"})
            stream.width, stream.height, stream.pix_fmt = 160, 96, "yuv420p"
            start = time.monotonic()
            for k in range(75):
                image = np.full((96, 160, 3), 3 * k, np.uint8)
                container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
                time.sleep(max(0.0, start + (k + 1) / 25 - time.monotonic()))
            container.mux(stream.encode())

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    began = time.monotonic()
    source = open_source(url, stream_timeout_s=2.0)
    grey = [int(rgb[0, 0, 0]) for _, rgb in source]
    sender.join()
    assert source.live and len(grey) + source.dropped >= 60  # localhost UDP: hardly anything is lost
    assert (np.diff(grey) > 0).all() and grey[-1] >= 3 * 70 - 3
    assert time.monotonic() - began < 15.0  # ended by the 2 s timeout, not OpenCV's 30 s


class _FastCamera:
    """A live capture that delivers 50 frames as fast as it can, then ends."""

    def __init__(self) -> None:
        self.sent = 0

    def grab(self) -> bool:
        time.sleep(0.001)
        if self.sent == 50:
            return False
        self.sent += 1
        return True

    def retrieve(self) -> tuple[bool, np.ndarray]:
        return True, np.full((2, 2, 3), self.sent % 256, np.uint8)

    def release(self) -> None:
        pass


def test_a_live_source_drops_frames_instead_of_falling_behind() -> None:
    source = FrameSource("stream", 1000.0, 0, live=True)
    source._numbered = _LatestFrame(_FastCamera(), source).frames()  # type: ignore[arg-type]
    taken = []
    for index, rgb in source:
        assert int(rgb[0, 0, 0]) == index  # numbered as the camera sent them
        taken.append(index)
        time.sleep(0.01)  # a consumer ten times slower than the camera
    assert taken == sorted(taken) and taken[-1] >= 50 - source.stride  # never far behind, to the end
    assert source.dropped == 50 - len(taken) > 20
    assert threading.active_count() >= 1


def test_ablation_runs_every_row_on_the_same_frames(clip: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["ablation", "--data", str(clip.parent), "--out", str(tmp_path / "abl")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "abl" / "ablation.json").read_text())
    assert list(report) == ["demo"]
    rows = report["demo"]
    for key in ("Baseline", "+CMC", "+ALT", "+CLS", "+DDCF", "+DDCF (authors')", "GOG", "crowdtrack"):
        assert {"HOTA", "T-mAP", "T-AP@10", "IDSW", "Tr-MAE", "Tr-nMAE", "PointHOTA", "fps"} <= set(rows[key])
        assert rows[key]["fps"] > 0
    assert rows["crowdtrack"]["IDs"] > 0 and rows["GOG"]["IDs"] > 0
    assert "| +DDCF |" in (tmp_path / "abl" / "ablation.md").read_text()
    missing = CliRunner().invoke(app, ["ablation", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "x")])
    assert missing.exit_code == 2 and "no crowdtrack sim sequences" in missing.output


def test_demo_scores_its_clip_and_gives_the_same_numbers_every_run(tmp_path: Path) -> None:
    runs = [CliRunner().invoke(app, ["demo", "--out", str(tmp_path / f"run{i}"), "--frames", "32"]) for i in (1, 2)]
    for result in runs:
        assert result.exit_code == 0, result.output
        assert "HOTA" in result.output and "people counted" in result.output
    tracks = [(tmp_path / f"run{i}" / "tracks" / "tracks.txt").read_bytes() for i in (1, 2)]
    assert len(tracks[0]) > 0 and tracks[0] == tracks[1]  # people confirmed from frame 25 on, identically


def test_ablation_rows_add_one_module_each_and_duplicate_removal_on_request() -> None:
    from dataclasses import replace

    from crowdtrack.jobs.ablation import DUPLICATE_RADIUS, rows
    from crowdtrack.track.config import preset, with_overrides
    from crowdtrack.track.dcf import AUTHORS_DCF

    plain, dedup = rows(), rows(remove_duplicates=True)
    assert plain["Baseline"].tracker == preset("paper")
    assert not plain["Baseline"].cmc and plain["+CMC"].cmc and plain["+CMC"].tracker == preset("paper")
    assert plain["+DDCF"].tracker == preset("paper").with_modules(alt=True, cls=True, ddcf=True)
    assert plain["+DDCF (authors')"].tracker == replace(plain["+DDCF"].tracker, dcf=AUTHORS_DCF)
    for key in ("Baseline", "+CMC", "+ALT", "+CLS", "+DDCF", "+DDCF (authors')"):
        radius = {"lifecycle.duplicate_radius": DUPLICATE_RADIUS}
        assert dedup[key].tracker == with_overrides(plain[key].tracker, radius)
    assert dedup["crowdtrack"] == plain["crowdtrack"]  # ours relinks instead
