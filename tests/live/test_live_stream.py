"""``crowdtrack track udp://... --serve`` on a live MPEG-TS stream, in Chromium, off the loopback.

A simulated clip is sent as a live UDP/MPEG-TS stream on localhost (H.264, two frames a second, so
that the tracker keeps up on a 2-core machine) with a 5.5 s silence in the middle. The server
listens on 0.0.0.0 with a token: requests without it are refused. Two pages show the people at
their true map positions; the silence shows as a stalled source on both and then clears, the run
goes on; a low density threshold raises an alert on both pages.

A stream's frames are numbered as they arrive, and the frames the reader drops while the tracker
loads its weights are not numbered, so a page's frame k may be the clip's frame k + d for a small d
(at most the frames dropped): the positions are checked against the truth at the best d in 0..10
(over 10 frames the people and the drone move less than the tracker's own error on this 320 px
clip, so d itself is not identifiable). The pose that put them on the map is the telemetry row of
the frame's number, so the same d shifts it too (the clip's drone flies 1.5 m/s and turns 4 degrees
a second: about 6 cm a frame), hence a looser median than for a file (1.0 m instead of 0.6 m).
That is a limit of a stream numbered by arrival, which the stream's own timestamps would lift.
Nothing is lost after the start: every frame sent is either tracked or counted as dropped. The
telemetry is the clip's own ``telemetry.csv`` (one row a frame), longer than the frames the stream
delivers: the map after the flight still comes out.
"""

from __future__ import annotations

import http.client
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from tests.helpers.browser import Visit  # noqa: E402
from tests.helpers.udp import free_udp_port  # noqa: E402
from tests.live.conftest import (  # noqa: E402
    FRAMES,
    StreamSender,
    Tracking,
    assert_near_truth,
    distances_m,
    ground_truth,
    lines_file,
)

TOKEN = "test-token-5f3a9c"
#: Less probing before the stream opens (FFmpeg's default reads seconds of it), set for OpenCV's FFmpeg.
CAPTURE_OPTIONS = {"OPENCV_FFMPEG_CAPTURE_OPTIONS": "analyzeduration;300000|probesize;50000"}
GAP_AFTER, GAP_S = 22, 5.5
#: Median distance of the markers to the truth: see the module's docstring.
STREAM_MEDIAN_ERROR_M = 1.0


def _status(port: int, path: str, headers: dict | None = None) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", path, headers=headers or {})
    status = conn.getresponse().status
    conn.close()
    return status


def _position_error(visit: Visit, truth: dict[int, np.ndarray]) -> np.ndarray:
    """Each marker's distance to the nearest true person, m, at the stream offset that fits best."""
    got = visit.eval("({frame: window.__live.frame, ll: window.__live.markerLatLngs()})")
    latlon = np.array(got["ll"]).reshape(-1, 2)
    errors = [distances_m(latlon, truth[got["frame"] + d]) for d in range(0, 11) if got["frame"] + d in truth]
    return min(errors, key=np.median)


def test_a_live_udp_stream_with_a_gap_served_with_a_token(browser: object, clip: Path, tmp_path: Path) -> None:
    port = free_udp_port()
    sender = StreamSender(clip / "tiny.mp4", port, period_s=0.5, gap_after=GAP_AFTER, gap_s=GAP_S,
                          hold_after=10**6)
    out = tmp_path / "run"
    run = Tracking([f"udp://127.0.0.1:{port}", "--telemetry", str(clip / "telemetry.csv"),
                    "--camera", str(clip / "camera.json"),
                    "--out", str(out), "--lines", str(lines_file(clip, tmp_path)), "--serve", "0.0.0.0:0",
                    "--token", TOKEN, "--linger", "30", "--set", "confirmation.min_hits=5"], env=CAPTURE_OPTIONS)
    truth = ground_truth(clip)
    try:
        assert run.url.startswith("http://0.0.0.0:") and run.url.endswith(f"?token={TOKEN}")
        for path in ("/", "/state", "/events", "/state?token=wrong"):
            assert _status(run.port, path) == 401
        assert _status(run.port, "/state", {"Authorization": f"Bearer {TOKEN}"}) == 200
        url = run.url.replace("0.0.0.0", "127.0.0.1")
        pages = [Visit(browser, url), Visit(browser, url)]
        for visit in pages:
            visit.page.wait_for_function("window.__live.markerCount() > 2", timeout=60000)
            error = _position_error(visit, truth)
            assert_near_truth(error, median_m=STREAM_MEDIAN_ERROR_M)
        for visit in pages:  # the silence, seen as such, then the frames again
            visit.page.wait_for_function("window.__live.state.source === 'stalled'", timeout=60000)
            assert "stalled" in visit.page.locator("#link-text").inner_text()
        stalled_at = pages[1].eval("window.__live.frame")
        for visit in pages:
            visit.page.wait_for_function(f"window.__live.state.source === 'ok' && window.__live.frame > {stalled_at}",
                                         timeout=30000)
            # raised on the page (it may have cleared since: the log keeps it)
            visit.page.wait_for_function("window.__live.log.some(a => a.zone === 'plaza' && a.state === 'raised')",
                                         timeout=30000)
            assert "raised: zone plaza" in visit.page.locator("#alert-log").inner_text()
        error = _position_error(pages[1], truth)  # after the silence
        assert_near_truth(error, median_m=STREAM_MEDIAN_ERROR_M)
        pages[0].close()
        pages[1].page.wait_for_function("window.__live.state.finished === true", timeout=60000)
        assert pages[1].errors == [] and pages[1].outside == []
        pages[1].close()
    finally:
        code = run.stop()
    assert sender.error is None and sender.sent == FRAMES
    summary = json.loads((out / "summary.json").read_text())
    alerts = [json.loads(line) for line in (out / "alerts.jsonl").read_text().splitlines()]
    kinds = [(a["kind"], a["state"]) for a in alerts]
    assert ("source", "raised") in kinds and ("source", "cleared") in kinds and ("zone", "raised") in kinds
    assert summary["finished"] and summary["frames"] + summary["dropped_frames"] == FRAMES  # every frame sent
    assert (out / "report.html").is_file(), "".join(run.output)
    assert code is not None
