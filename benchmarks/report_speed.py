"""The report page with large data, in Chromium: page size, time to ready, and one frame's step.

Usage::

    python benchmarks/report_speed.py [--tracks 1000] [--frames 2000]     (2,000,000 points)

People walk straight lines, all in view all the time (the busiest case for the markers and their
trails); the page is written by ``write_report`` and opened from ``file://`` in Debian's Chromium
through Playwright, as the browser tests do. Steps 60 frames and reports the median and largest
time of ``setFrame`` and the median time to the second animation frame after it (painted).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' browser helpers

from playwright.sync_api import sync_playwright  # noqa: E402

from crowdtrack.viz import write_report  # noqa: E402
from tests.viz.test_report import M_PER_DEG_LAT, M_PER_DEG_LON, ORIGIN, synthetic_data  # noqa: E402
from tests.viz.test_report_browser import ARGS, CHROMIUM, Visit  # noqa: E402

STEP = """async () => {
  const raf = () => new Promise(r => requestAnimationFrame(() => r()));
  const sync = [], painted = [];
  for (let k = 100; k < 160; k++) {
    await raf();
    const t0 = performance.now();
    window.__report.setFrame(k);
    const t1 = performance.now();
    await raf(); await raf();
    sync.push(t1 - t0); painted.push(performance.now() - t0);
  }
  const med = a => a.slice().sort((x, y) => x - y)[a.length >> 1];
  return {step_median_ms: med(sync), step_max_ms: Math.max(...sync), painted_median_ms: med(painted),
          markers: window.__report.markerCount()};
}"""


def walkers(tracks: int, frames: int, fps: float) -> dict:
    """The report data of ``tracks`` people walking straight for ``frames`` frames."""
    rng = np.random.default_rng(0)
    start, vel = rng.uniform(-100, 100, (tracks, 2)), rng.normal(0, 1.0, (tracks, 2))
    t = np.arange(frames) / fps
    east, north = start[:, :1] + vel[:, :1] * t, start[:, 1:] + vel[:, 1:] * t
    data = synthetic_data(num_frames=frames, fps=fps)
    data["points"] = {"frame": np.repeat(np.arange(1, frames + 1), tracks), "track": np.tile(np.arange(1, tracks + 1),
                                                                                             frames),
                      "lon": (ORIGIN["lon"] + east / M_PER_DEG_LON).T.ravel(),
                      "lat": (ORIGIN["lat"] + north / M_PER_DEG_LAT).T.ravel(),
                      "speed_mps": np.tile(np.hypot(vel[:, 0], vel[:, 1]), frames)}
    data["counts"]["per_frame"] = [tracks] * frames
    data["zones"][0]["occupancy"] = [0] * frames
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=2000)
    args = parser.parse_args()
    data = walkers(args.tracks, args.frames, 25.0)
    t0 = time.perf_counter()
    page = write_report(Path(tempfile.mkdtemp()) / "report", data)
    print(f"{args.tracks * args.frames:,} points; write_report {time.perf_counter() - t0:.1f} s; "
          f"page {page.stat().st_size / 1e6:.1f} MB")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        t0 = time.perf_counter()
        visit = Visit(browser, page.as_uri())
        ready = time.perf_counter() - t0
        print(f"open -> ready {ready:.1f} s; in the page (ms): {visit.eval('window.__report.timing')}; "
              f"renderer {visit.eval('window.__report.renderer')}")
        print(visit.eval(STEP), "page errors:", visit.errors, "outside requests:", visit.outside)
        visit.close()
        browser.close()


if __name__ == "__main__":
    main()
