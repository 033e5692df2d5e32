"""``crowdtrack track --serve`` end to end in Chromium: a simulated clip tracked live, two pages.

Both pages show the people at their true map positions (the simulator's ground truth), within a
second of each frame being processed; a zone whose density threshold is set low raises an alert on
both pages, in ``alerts.jsonl`` and at a local webhook; closing one page does not disturb the other;
the run's usual files and ``report.html`` appear as without ``--serve``.

Skipped where Chromium or Playwright is missing, unless CI is set (as the report's browser tests).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from tests.helpers.browser import Visit  # noqa: E402
from tests.live.conftest import (  # noqa: E402
    FRAMES,
    MEDIAN_ERROR_M,
    Tracking,
    assert_near_truth,
    distances_m,
    ground_truth,
    lines_file,
)


def _snapshot(visit: Visit) -> tuple[int, np.ndarray]:
    """The frame a page shows and its markers' [lat, lon], read at one moment."""
    got = visit.eval("({frame: window.__live.frame, ll: window.__live.markerLatLngs()})")
    return got["frame"], np.array(got["ll"]).reshape(-1, 2)


def test_two_pages_follow_a_run_live_with_positions_and_alerts(browser: object, clip: Path, tmp_path: Path,
                                                               webhook: object) -> None:
    out = tmp_path / "run"
    lines = lines_file(clip, tmp_path)
    run = Tracking([str(clip / "tiny.mp4"), "--telemetry", str(clip / "telemetry.csv"), "--out", str(out),
                    "--lines", str(lines), "--serve", "127.0.0.1:0", "--linger", "30",
                    "--alert-webhook", webhook.url, "--set", "confirmation.min_hits=5"])  # type: ignore[attr-defined]
    truth = ground_truth(clip)
    try:
        pages = [Visit(browser, run.url), Visit(browser, run.url)]
        # a third viewer that leaves at once, while the run is young: the others must go on updating
        # (closed later, after the checks below, the run may already have ended: a 40-frame clip is
        # done in a couple of seconds)
        leaving = Visit(browser, run.url)
        leaving.page.wait_for_function("window.__live.updates >= 1", timeout=60000)
        leaving.close()
        updates = pages[1].eval("window.__live.updates")
        checked = 0
        for _ in range(40):  # positions at several frames while the run goes on
            for visit in pages:
                visit.page.wait_for_function("window.__live.markerCount() > 2", timeout=60000)
                frame, latlon = _snapshot(visit)
                assert_near_truth(distances_m(latlon, truth[frame]))
                checked += 1
            if checked >= 6:
                break
            pages[0].page.wait_for_timeout(400)
        for visit in pages:
            visit.page.wait_for_function("window.__live.alerts.some(a => a.zone === 'plaza')", timeout=60000)
            banner = visit.page.locator("#alert-banner")
            assert banner.is_visible() and "plaza" in banner.inner_text()
            assert visit.eval("window.__live.beeps") >= 1
            assert visit.eval("window.__live.images") >= 1  # the frame's picture, sent beside the states
        pages[0].close()
        pages[1].page.wait_for_function("window.__live.state.finished === true", timeout=90000)
        last = pages[1].eval("window.__live.state")
        assert pages[1].eval("window.__live.updates") > updates and last["frame"] == FRAMES
        latencies = np.array(pages[1].eval("window.__live.latencies"))
        assert len(latencies) > 10 and np.percentile(latencies, 95) < 1000  # drawn within 1 s of processing
        assert pages[1].errors == [] and pages[1].outside == []
        frame, latlon = _snapshot(pages[1])
        assert np.median(distances_m(latlon, truth[frame])) < MEDIAN_ERROR_M
        pages[1].close()
    finally:
        run.stop()
    alerts = [json.loads(line) for line in (out / "alerts.jsonl").read_text().splitlines()]
    raised = [a for a in alerts if a["state"] == "raised" and a.get("zone") == "plaza"]
    assert raised and raised[0]["metric"] == "density_per_m2" and raised[0]["value"] >= 0.0004
    assert any(a.get("zone") == "plaza" and a["state"] == "raised" for a in webhook.got)  # type: ignore[attr-defined]
    assert (out / "report.html").is_file() and json.loads((out / "summary.json").read_text())["frames"] == FRAMES
