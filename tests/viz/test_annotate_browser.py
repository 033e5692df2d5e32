"""The annotation page in a real Chromium: the localiser's points drawn, clicks that add and remove
heads (through zoom and pan), keyboard navigation, and Save writing exactly what was clicked.

The server runs in a thread the test starts and stops; the page is also opened from disk
(``--no-serve``), where Save is a download. Skipped like the report's browser tests where
/usr/bin/chromium is missing and CI is not set.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from crowdtrack.io.mot import read_mot
from crowdtrack.io.training_data import read_labelled_frames
from crowdtrack.jobs.annotate import AnnotationSession, annotate
from tests.helpers.browser import Visit

#: How close a saved point must be to where the test clicked, image px (the brief's 1 px).
CLICK_TOLERANCE_PX = 1.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``crowdtrack sim --preset tiny --frames 20``: its video."""
    from typer.testing import CliRunner

    from crowdtrack.cli.app import app

    out = tmp_path_factory.mktemp("clip")
    result = CliRunner().invoke(app, ["sim", "--preset", "tiny", "--frames", "20", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out / "tiny" / "tiny.mp4"


class Page(Visit):
    """The annotation page with its errors and any request leaving the machine recorded."""

    READY = "window.__annotateReady === true"
    VIEWPORT = {"width": 1200, "height": 800}

    def drawn(self) -> np.ndarray:
        """(k, 2) centres of the markers drawn on the page, image px."""
        xy = self.eval("[...document.querySelectorAll('#marks circle.ct-head')].map(c => "
                       "[Number(c.getAttribute('cx')), Number(c.getAttribute('cy'))])")
        return np.array(xy, np.float64).reshape(-1, 2)

    def screen(self, x: float, y: float) -> tuple[float, float]:
        """Where image point (x, y) is on the screen, from the image element's own box on screen (not
        from the page's view state, so a wrong zoom or pan would show)."""
        left, top, width, height, w, h = self.eval(
            "(() => { const i = document.getElementById('image'), r = i.getBoundingClientRect(); "
            "return [r.left, r.top, r.width, r.height, +i.getAttribute('width'), +i.getAttribute('height')]; })()")
        return left + x * width / w, top + y * height / h

    def visible(self) -> tuple[float, float, float, float]:
        """The part of the image on screen now, (x0, y0, x1, y1) in image px."""
        left, top, right, bottom = self.eval(
            "(() => { const r = document.getElementById('viewport').getBoundingClientRect(); "
            "return [r.left, r.top, r.right, r.bottom]; })()")
        (ax, ay), (bx, by) = self.screen(0, 0), self.screen(1, 1)
        sx, sy = bx - ax, by - ay
        w, h = self.eval("['width', 'height'].map(a => +document.getElementById('image').getAttribute(a))")
        return max(0, (left - ax) / sx), max(0, (top - ay) / sy), min(w, (right - ax) / sx), min(h, (bottom - ay) / sy)

    def press(self, key: str) -> None:
        """A key, then wait for the frame it shows to be decoded (as a user would see it)."""
        self.page.keyboard.press(key)
        self.page.wait_for_function("(i => i.complete && i.naturalWidth > 0)(document.getElementById('image'))")

    def click(self, x: float, y: float) -> None:
        self.page.mouse.click(*self.screen(x, y))

    def close(self) -> None:
        self.page.close()


def empty_spots(points: np.ndarray, count: int, box: tuple[float, float, float, float], clear_px: float = 12.0
                ) -> np.ndarray:
    """``count`` image points inside ``box`` (x0, y0, x1, y1) at least ``clear_px`` from every point,
    from each other and from the box's edges (a fixed grid scan: the same every run)."""
    chosen: list[tuple[float, float]] = []
    x0, y0, x1, y1 = box
    for y in np.arange(y0 + 20.5, y1 - 20, 9.0):
        for x in np.arange(x0 + 20.25, x1 - 20, 13.0):
            taken = np.vstack([points, np.array(chosen).reshape(-1, 2)])
            if not len(taken) or np.hypot(*(taken - [x, y]).T).min() > clear_px:
                chosen.append((float(x), float(y)))
                if len(chosen) == count:
                    return np.array(chosen)
    raise AssertionError("no empty spots on the frame")


def loneliest(points: np.ndarray) -> int:
    """The index of the point farthest from its nearest neighbour (a click on it can mean only it)."""
    dist, _ = cKDTree(points).query(points, k=2)
    return int(np.argmax(dist[:, 1]))


def assert_same_points(got: np.ndarray, want: np.ndarray, tol: float) -> None:
    """``got`` and ``want`` hold the same points, one for one, each within ``tol`` px."""
    assert got.shape == want.shape, (got.shape, want.shape)
    if len(want):
        dist, index = cKDTree(got).query(want)
        assert dist.max() <= tol, dist.max()
        assert len(set(index.tolist())) == len(want)  # one saved point per expected one


@pytest.fixture
def served(clip: Path, tmp_path: Path) -> Iterator[AnnotationSession]:
    with annotate(clip, tmp_path / "data", frames=10) as session:
        thread = threading.Thread(target=session.serve_forever, daemon=True)
        thread.start()
        yield session
        session.shutdown()
        thread.join(timeout=10)
        assert not thread.is_alive()


def test_clicks_add_and_remove_heads_and_save_writes_exactly_them(browser: object, served: AnnotationSession,
                                                                  tmp_path: Path) -> None:
    frames = served.frames
    page = Page(browser, served.url)
    w, h = frames.width, frames.height
    start = [p.copy() for p in frames.points]
    assert all(len(p) > 5 for p in start[:2])

    # frame 1: the localiser's points are drawn; add two heads, remove one pre-filled point (clicked 1 px off it)
    np.testing.assert_array_equal(page.drawn(), start[0])
    added1 = empty_spots(start[0], 2, (0, 0, w, h))
    gone = loneliest(start[0])
    for x, y in added1:
        page.click(x, y)
    page.click(start[0][gone, 0] + 1.0, start[0][gone, 1] - 0.5)
    want1 = np.vstack([np.delete(start[0], gone, axis=0), added1])
    assert_same_points(page.drawn(), want1, CLICK_TOLERANCE_PX)
    assert page.eval("window.__annotate.dirty") is True

    # frame 2 by the keyboard; zoom in and pan (a drag adds nothing), then add one head
    page.press("ArrowRight")
    assert page.eval("window.__annotate.frame") == 2
    np.testing.assert_array_equal(page.drawn(), start[1])
    for _ in range(3):
        page.page.keyboard.press("+")
    assert page.eval("window.__annotate.scale") > 1.9 * page.eval("(() => { const r = document.getElementById("
                                                                  "'viewport').getBoundingClientRect(); return "
                                                                  f"Math.min(r.width / {w}, r.height / {h}); }})()")
    centre = page.screen(w / 2, h / 2)
    page.page.mouse.move(*centre)
    page.page.mouse.down()
    page.page.mouse.move(centre[0] - 120, centre[1] - 60, steps=5)
    page.page.mouse.up()
    assert len(page.drawn()) == len(start[1])  # the drag panned
    x0, y0, x1, y1 = page.visible()
    assert x1 - x0 < 0.6 * w and x0 > 0  # zoomed in, and panned off the image's left part
    added2 = empty_spots(start[1], 1, (x0, y0, x1, y1))
    page.click(*added2[0])
    want2 = np.vstack([start[1], added2])
    assert_same_points(page.drawn(), want2, CLICK_TOLERANCE_PX)

    # back to frame 1 with the button: the clicks are still there
    page.page.click("#prev")
    assert_same_points(page.drawn(), want1, CLICK_TOLERANCE_PX)

    page.page.click("#save")
    page.page.wait_for_function("window.__annotate.lastSave !== null", timeout=15000)
    assert page.eval("window.__annotate.lastSave") == {"folder": str(frames.folder), "frames": 10,
                                                       "points": sum(map(len, start)) + 2}
    assert "saved" in page.page.locator("#status").inner_text()
    assert page.eval("window.__annotate.dirty") is False
    assert page.errors == [] and page.outside == []
    page.close()

    gt = read_mot(tmp_path / "data" / "tiny" / "gt" / "gt.txt")
    saved = [gt.xy[gt.frame == k] for k in range(1, 11)]
    assert_same_points(saved[0], want1, CLICK_TOLERANCE_PX)
    assert cKDTree(saved[0]).query(start[0][gone])[0] > 3  # the removed point is gone
    assert_same_points(saved[1], want2, CLICK_TOLERANCE_PX)
    for k in range(2, 10):
        np.testing.assert_allclose(saved[k], start[k], rtol=0, atol=1e-9)  # untouched frames: as pre-filled
    labelled = read_labelled_frames(tmp_path / "data")
    assert [len(p) for p in labelled.points] == [len(p) for p in saved]


def test_opened_from_disk_save_downloads_the_gt_file(browser: object, clip: Path, tmp_path: Path) -> None:
    with annotate(clip, tmp_path / "data", frames=3, serve=False) as session:
        assert session.page is not None
        frames = session.frames
    page = Page(browser, session.page.as_uri(), accept_downloads=True)
    assert page.eval("document.getElementById('image').naturalWidth") == frames.width  # the frame, read from disk
    np.testing.assert_array_equal(page.drawn(), frames.points[0])
    added = empty_spots(frames.points[0], 1, (0, 0, frames.width, frames.height))
    page.click(*added[0])
    page.press("End")
    gone = loneliest(frames.points[2])
    page.click(*frames.points[2][gone])
    with page.page.expect_download() as download:
        page.page.keyboard.press("Control+s")
    target = tmp_path / "data" / "tiny" / "gt" / "gt.txt"
    target.parent.mkdir()
    download.value.save_as(target)
    assert download.value.suggested_filename == "gt.txt"
    assert page.errors == [] and page.outside == []
    page.close()

    labelled = read_labelled_frames(tmp_path / "data")  # the download, moved into place, is the training labels
    assert_same_points(labelled.points[0], np.vstack([frames.points[0], added]), CLICK_TOLERANCE_PX)
    np.testing.assert_allclose(labelled.points[1], frames.points[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(labelled.points[2], np.delete(frames.points[2], gone, axis=0), rtol=0, atol=1e-9)


def test_undo_and_a_click_off_the_image(browser: object, served: AnnotationSession) -> None:
    page = Page(browser, served.url)
    start = served.frames.points[0]
    page.click(*start[loneliest(start)])
    assert len(page.drawn()) == len(start) - 1
    page.page.keyboard.press("u")
    np.testing.assert_array_equal(page.drawn(), start)  # the removed point back where it was
    page.press("Home")
    page.click(-30, served.frames.height / 2)  # beside the image: nothing happens
    np.testing.assert_array_equal(page.drawn(), start)
    assert page.eval("window.__annotate.points(1)") == start.tolist()
    assert page.errors == [] and page.outside == []
    page.close()
