"""The report page in a real Chromium: markers per frame, the slider, video seeking, no network.

The browser comes from ``tests/helpers/browser.py``: skipped only where /usr/bin/chromium is missing
and CI is not set; on CI a missing browser fails, so these tests never pass silently there.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.io.video import VideoWriter
from crowdtrack.viz import ReportConfig, write_report
from tests.helpers.browser import Visit, served
from tests.viz.test_report import ORIGIN, synthetic_data


def expected_latlngs(data: dict, frame: int) -> np.ndarray:
    """[lat, lon] of the points of one frame, by track."""
    p = data["points"]
    rows = [(p["track"][i], p["lat"][i], p["lon"][i]) for i, f in enumerate(p["frame"]) if f == frame]
    return np.array([r[1:] for r in sorted(rows)]).reshape(-1, 2)


def test_markers_follow_the_frame_and_the_slider(browser: object, tmp_path: Path) -> None:
    data = synthetic_data()
    write_report(tmp_path, data)
    with served(tmp_path) as url:
        visit = Visit(browser, f"{url}/report.html")
        assert visit.eval("window.__report.renderer") == "svg"
        assert visit.eval("window.__report.frame") == 1
        visit.eval("window.__report.setFrame(10)")
        assert visit.eval("window.__report.markerCount()") == 2
        assert visit.eval("document.querySelectorAll('path.ct-person').length") == 2  # drawn, not only counted
        at10 = visit.markers()
        np.testing.assert_allclose(at10, expected_latlngs(data, 10), atol=1e-7)
        visit.eval("window.__report.setFrame(25)")
        assert visit.eval("window.__report.markerCount()") == 3
        visit.page.locator("#slider").fill("40")  # a user moving the slider
        assert visit.eval("window.__report.frame") == 40
        at40 = visit.markers()
        np.testing.assert_allclose(at40, expected_latlngs(data, 40), atol=1e-7)
        assert np.abs(at40[0] - at10[0]).max() > 1e-5  # track 1 walked on
        assert visit.eval("document.querySelectorAll('path.ct-drone').length") == 1
        assert "heading_deg" in visit.page.locator("#warning").inner_text()
        assert visit.page.locator("#lines-table tbody tr").count() == 1
        assert visit.page.locator("#zones-table tbody td").last.inner_text() == "0"  # frame 40: the zone is empty
        assert visit.errors == [] and visit.outside == []
        visit.close()


def test_canvas_renderer_for_many_points(browser: object, tmp_path: Path) -> None:
    write_report(tmp_path, synthetic_data(), config=ReportConfig(canvas_above=1))
    with served(tmp_path) as url:
        visit = Visit(browser, f"{url}/report.html")
        assert visit.eval("window.__report.renderer") == "canvas"
        visit.eval("window.__report.setFrame(25)")
        assert visit.eval("window.__report.markerCount()") == 3
        assert visit.eval("document.querySelectorAll('path.ct-person').length") == 0
        assert visit.eval("document.querySelectorAll('.leaflet-people-pane canvas').length") == 1
        assert visit.errors == [] and visit.outside == []
        visit.close()


def test_works_opened_from_a_file(browser: object, tmp_path: Path) -> None:
    page = write_report(tmp_path, synthetic_data())
    visit = Visit(browser, page.as_uri())
    visit.eval("window.__report.setFrame(40)")
    assert visit.eval("window.__report.markerCount()") == 2
    assert visit.errors == [] and visit.outside == []
    visit.close()


def test_a_tile_url_is_the_only_way_out(browser: object, tmp_path: Path) -> None:
    tiles = "https://tiles.invalid/{z}/{x}/{y}.png"
    write_report(tmp_path, synthetic_data(tile_url=tiles, tile_attribution="<b>x</b>"))
    with served(tmp_path) as url:
        visit = Visit(browser, f"{url}/report.html")
        assert visit.outside and all(u.startswith("https://tiles.invalid/") for u in visit.outside)
        assert "<b>x</b>" in visit.page.locator(".leaflet-control-attribution").inner_text()  # text, not markup
        assert visit.errors == []
        visit.close()


@contextmanager
def opened(folder: Path, how: str) -> Iterator[str]:
    """The URL of folder/report.html, served over HTTP or as a file."""
    if how == "file":
        yield (folder / "report.html").as_uri()
        return
    with served(folder) as url:
        yield f"{url}/report.html"


# http.server answers no range requests, so the page has to fetch the video into a blob to seek it
@pytest.mark.parametrize("how", ["http", "file"])
def test_seeking_the_video_moves_the_map(browser: object, tmp_path: Path, how: str) -> None:
    data = synthetic_data(num_frames=30)
    data["points"] = {k: [v for v, f in zip(col, data["points"]["frame"], strict=True) if f <= 30]
                      for k, col in data["points"].items()}
    data["zones"][0]["occupancy"] = data["zones"][0]["occupancy"][:30]
    clip = tmp_path / "clip.mp4"
    with VideoWriter(clip, 64, 48, 10.0) as writer:
        for i in range(30):
            writer.write(np.full((48, 64, 3), 8 * i, np.uint8))
    report = tmp_path / "report"
    write_report(report, data, clip)
    with opened(report, how) as url:
        visit = Visit(browser, url)
        visit.page.wait_for_function("(v => v.readyState >= 2 && v.seekable.length && v.seekable.end(0) > 2.5)"
                                     "(document.getElementById('video'))", timeout=10000)
        visit.eval("document.getElementById('video').currentTime = 2.0")  # frame 21 at 10 fps
        visit.page.wait_for_function("window.__report.frame === 21", timeout=10000)
        np.testing.assert_allclose(visit.markers(), expected_latlngs(data, 21), atol=1e-7)
        visit.eval("window.__report.setFrame(5)")  # the map's own seek moves the video as well
        visit.page.wait_for_function("Math.abs(document.getElementById('video').currentTime - 0.41) < 0.02")
        assert visit.eval("window.__report.frame") == 5
        visit.page.locator("#slider").fill("15")  # and so does the slider
        visit.page.wait_for_function("Math.abs(document.getElementById('video').currentTime - 1.41) < 0.02")
        assert visit.eval("window.__report.frame") == 15
        shot = tmp_path / f"report-{how}.png"
        visit.page.screenshot(path=str(shot), full_page=True)
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert visit.errors == [] and visit.outside == []
        visit.close()


def test_an_unplayable_video_leaves_the_map_working(browser: object, tmp_path: Path) -> None:
    write_report(tmp_path, synthetic_data(video="video.mp4"))
    (tmp_path / "video.mp4").write_bytes(b"not a video")
    visit = Visit(browser, (tmp_path / "report.html").as_uri())
    visit.page.wait_for_selector("#video-error:not([hidden])", timeout=10000)
    visit.page.locator("#slider").fill("10")
    assert visit.eval("window.__report.markerCount()") == 2
    assert visit.errors == [] and visit.outside == []
    visit.close()


def test_a_background_image_is_drawn_without_a_request(browser: object, tmp_path: Path) -> None:
    import cv2

    from crowdtrack.viz import raster_layer

    cv2.imwrite(str(tmp_path / "ortho.jpg"), np.full((16, 16, 3), 90, np.uint8))
    raster = raster_layer(tmp_path / "ortho.jpg", (ORIGIN["lat"] - 0.0002, ORIGIN["lon"] - 0.0003,
                                                   ORIGIN["lat"] + 0.0002, ORIGIN["lon"] + 0.0003))
    page = write_report(tmp_path / "r", synthetic_data(raster=raster))
    visit = Visit(browser, page.as_uri())
    assert visit.eval("document.querySelectorAll('img.ct-raster').length") == 1
    assert visit.eval("document.querySelector('img.ct-raster').naturalWidth") == 16  # decoded
    assert visit.errors == [] and visit.outside == []
    visit.close()


def test_the_report_of_a_sim_clip_shows_its_people_frame_by_frame(browser: object, tmp_path: Path) -> None:
    """End to end: a ``crowdtrack sim`` clip, its true tracks through ``crowdtrack geo`` (telemetry,
    camera, video), and the page in Chromium: every tracked point of a frame is a marker at its
    geo-referenced place, the markers move with the video, nothing leaves the machine."""
    import csv

    from typer.testing import CliRunner

    from crowdtrack.cli.app import app
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    config, base = load_preset("tiny")
    clip = simulate_clip(config, 3, tmp_path, base)
    out = tmp_path / "map"
    result = CliRunner().invoke(app, ["geo", str(clip / "gt" / "gt.txt"), "--telemetry", str(clip / "telemetry.csv"),
                                      "--camera", str(clip / "camera.json"), "--out", str(out),
                                      "--video", str(clip / "tiny.mp4")])
    assert result.exit_code == 0, result.output
    with open(out / "tracks.csv") as fh:
        rows = [r for r in csv.DictReader(fh)]
    visit = Visit(browser, (out / "report.html").as_uri())  # file://: the video seeks at once
    settled = "k => { const v = document.querySelector('video'); return v.readyState >= 2 && !v.seeking && " \
              "window.__report.frame === k; }"
    visit.page.wait_for_function("document.querySelector('video').readyState >= 2", timeout=10000)
    for frame in (10, 45):
        visit.eval(f"window.__report.setFrame({frame})")
        visit.page.wait_for_function(settled, arg=frame, timeout=20000)  # the video agrees with the map
        want = sorted((float(r["lat"]), float(r["lon"])) for r in rows if int(r["frame"]) == frame)
        got = sorted(map(tuple, visit.markers().tolist()))
        assert len(got) == len(want) > 10
        np.testing.assert_allclose(got, want, atol=1e-7)
    before = visit.markers()
    visit.eval("(() => { document.querySelector('video').currentTime = 0.5; })()")
    visit.page.wait_for_function(settled, arg=13, timeout=20000)  # 0.5 s at 25 fps: frame 13
    assert not np.array_equal(visit.markers(), before)
    visit.page.screenshot(path=str(tmp_path / "sim_report.png"))
    assert visit.errors == [] and visit.outside == []
    visit.close()
