"""The live monitor's cost and delay: tracker frame rate with 0 and 2 viewers, update latency p95.

A ``crowdtrack sim`` clip (``--preset``, default ``demo``: 960 x 540, about 120 people) is rendered
and decoded once; the whole online system (``crowdtrack.jobs._online.run``: DOT-lite, CMC, CLS,
DDCF) tracks it with the live monitor attached (``--serve`` as ``crowdtrack track`` runs it: map
positions from the clip's telemetry, a zone with a density alert, JPEG frames at 5 a second), in
rounds that alternate 0 viewers and 2 viewers so that drifting machine load hits both alike.

On a shared machine the wall-clock frame rate swings with other work by more than the monitor
could cost, so the cost is also measured where that load cannot reach it: the CPU time of the
tracking thread per frame (``time.thread_time``; it includes the monitor's own work after each
frame, which is also timed alone), and the CPU time of the whole process (the server's thread,
which shares the cores) per frame.

Viewers are either two Python clients reading ``/events`` (``--viewers sse``: latency = received
minus the moment the tracker finished the frame) or two Chromium pages (``--viewers browser``:
latency = the page's own measure, after the animation frame that painted the update; the pages'
rendering shares the machine's cores with the tracker, which the fps then shows).

Usage::

    python benchmarks/live_latency.py [--preset demo] [--frames 60] [--rounds 3] [--viewers sse|browser]
"""

from __future__ import annotations

import argparse
import http.client
import json
import statistics
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from crowdtrack.io.source import FrameSource, open_source
from crowdtrack.io.weights import load_classifier, load_localiser
from crowdtrack.jobs._online import Settings, run
from crowdtrack.jobs.georeference import GeoOptions
from crowdtrack.jobs.live import LiveMonitor, LiveRequest, live_geo
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset
from crowdtrack.viz.live_page import render_live_page
from crowdtrack.viz.live_server import LiveServer, bind


class SseViewer(threading.Thread):
    """Reads /events and records, per update, received time minus the frame's processing time (ms)."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port, self.latencies, self.stop = port, [], False
        self.connected = threading.Event()

    def run(self) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        conn.request("GET", "/events")
        response = conn.getresponse()
        self.connected.set()
        while not self.stop:
            line = response.fp.readline()
            if not line:
                return
            if line.startswith(b"data: "):
                doc = json.loads(line[6:])
                if doc.get("processed_ms") and "history" not in doc:
                    self.latencies.append(time.time() * 1e3 - doc["processed_ms"])


def one_round(clip: Path, frames: list[np.ndarray], fps: float, viewers: int, kind: str, browser: object,
              localiser: object, classifier: object, tmp: Path, num_frames: int) -> tuple[dict, list[float]]:
    """Track the clip once with ``viewers`` viewers; returns the tracker's rates and the latencies, ms."""
    from crowdtrack.io.zones import read_lines_and_zones

    out = Path(tempfile.mkdtemp(dir=tmp))
    shapes = read_lines_and_zones(tmp / "zones.yaml")
    geo = live_geo(str(clip), clip / "telemetry.csv", clip / "camera.json", GeoOptions(), shapes, num_frames, fps,
                   None)
    monitor = LiveMonitor(out, LiveRequest(), fps, geo=geo, rules=shapes.alerts)
    server = LiveServer(bind("127.0.0.1", 0), render_live_page("bench", None), monitor.state_json, None)
    monitor.publish, monitor.viewers = server.publish, server.viewers
    server.start()
    clients, pages = [], []
    if kind == "sse":
        clients = [SseViewer(server.port) for _ in range(viewers)]
        for c in clients:
            c.start()
            c.connected.wait(10)
    else:
        for _ in range(viewers):
            page = browser.new_page(viewport={"width": 1400, "height": 900})  # type: ignore[attr-defined]
            page.goto(f"http://127.0.0.1:{server.port}/")
            page.wait_for_function("window.__live && window.__live.updates > 0", timeout=20000)
            pages.append(page)
    while server.viewers() < viewers:
        time.sleep(0.01)
    source = FrameSource("bench", fps, len(frames), _frames=iter(frames))
    hook = [0.0]

    def on_frame(*args: object) -> None:
        h0 = time.thread_time()
        monitor.on_frame(*args)  # type: ignore[arg-type]
        hook[0] += time.thread_time() - h0

    t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
    summary = run(source, out, Settings(), localiser, classifier, on_frame=on_frame)  # type: ignore[arg-type]
    wall, cpu, process = time.perf_counter() - t0, time.thread_time() - c0, time.process_time() - p0
    n = summary["frames_tracked"]
    time.sleep(0.5)
    latencies = [v for c in clients for v in c.latencies]
    for page in pages:
        latencies += page.evaluate("window.__live.latencies")
        page.close()
    for c in clients:
        c.stop = True
    server.stop()
    monitor.close()
    rates = {"fps": n / wall, "thread_ms": 1e3 * cpu / n, "process_ms": 1e3 * process / n, "hook_ms": 1e3 * hook[0] / n}
    return rates, latencies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--viewers", choices=("sse", "browser"), default="sse")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        config, base = load_preset(args.preset)
        clip = simulate_clip(replace(config, frames=args.frames), 7, tmp, base)
        source = open_source(clip / f"{config.name}.mp4")
        frames = [rgb for _, rgb in source]
        import csv

        with open(clip / "ground.csv") as fh:
            ll = np.array([[float(r["lat"]), float(r["lon"])] for r in csv.DictReader(fh)])
        (s, w), (n, e) = ll.min(axis=0), ll.max(axis=0)
        (tmp / "zones.yaml").write_text(f"zones:\n  - name: all\n    points: [[{s}, {w}], [{s}, {e}], [{n}, {e}], "
                                        f"[{n}, {w}]]\n    alert: {{density_per_m2: 4.0, for_s: 10}}\n")
        localiser, classifier = load_localiser(None), load_classifier(None)
        browser, playwright = None, None
        if args.viewers == "browser":
            from playwright.sync_api import sync_playwright

            playwright = sync_playwright().start()
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", headless=True,
                                                 args=["--no-sandbox", "--disable-gpu"])
        one_round(clip, frames[:10], source.fps, 0, args.viewers, browser, localiser, classifier, tmp,
                  len(frames))  # warm-up
        rates: dict[int, list[dict]] = {0: [], 2: []}
        latencies: list[float] = []
        for r in range(args.rounds):
            for viewers in ((0, 2) if r % 2 == 0 else (2, 0)):
                rate, lat = one_round(clip, frames, source.fps, viewers, args.viewers, browser, localiser, classifier,
                                      tmp, len(frames))
                rates[viewers].append(rate)
                latencies += lat
                print(f"round {r + 1}, {viewers} viewers: {rate['fps']:.2f} fps, tracking thread "
                      f"{rate['thread_ms']:.1f} ms CPU/frame (monitor {rate['hook_ms']:.2f}), process "
                      f"{rate['process_ms']:.1f} ms CPU/frame" + (
                          f", latency p50 {np.percentile(lat, 50):.0f} ms, p95 {np.percentile(lat, 95):.0f} ms"
                          if lat else ""), flush=True)
        if browser is not None:
            browser.close()
            playwright.stop()
    print(f"\n{args.preset}, {args.frames} frames x {args.rounds} rounds, viewers: {args.viewers}")
    for key, what in (("fps", "tracker fps (wall clock)"), ("thread_ms", "tracking thread, ms CPU per frame"),
                      ("process_ms", "whole process, ms CPU per frame"), ("hook_ms", "monitor, ms CPU per frame")):
        v0, v2 = (statistics.median(r[key] for r in rates[k]) for k in (0, 2))
        print(f"{what}, median: 0 viewers {v0:.2f}, 2 viewers {v2:.2f} ({(v2 / v0 - 1) * 100:+.1f} %)")
    print(f"update latency (frame processed -> {'drawn' if args.viewers == 'browser' else 'received'}): "
          f"p50 {np.percentile(latencies, 50):.0f} ms, p95 {np.percentile(latencies, 95):.0f} ms, "
          f"max {np.max(latencies):.0f} ms over {len(latencies)} updates")


if __name__ == "__main__":
    main()
