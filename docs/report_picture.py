"""The README's picture of the report page: the demo's ``report.html`` at one frame, in Chromium.

Usage::

    crowdtrack demo --out /tmp/demo
    python docs/report_picture.py /tmp/demo/tracks docs/report.jpg --frame 70

Serves the folder on 127.0.0.1 (so the video seeks), waits for the page, moves it to the frame,
checks that no page error happened and no request left the machine, and saves a 1600 x 900
screenshot as JPEG.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import tempfile
import threading
from pathlib import Path

import cv2
from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    """Serves files without a log line per request."""

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002  (the base class's name)
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--frame", type=int, default=70)
    args = parser.parse_args()
    handler = functools.partial(QuietHandler, directory=str(args.folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1600, "height": 900})
        errors: list[str] = []
        outside: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: outside.append(r.url) if "127.0.0.1" not in r.url else None)
        page.goto(f"http://127.0.0.1:{server.server_port}/report.html")
        page.wait_for_function("window.__mapReady === true", timeout=60_000)
        page.evaluate(f"window.__report.setFrame({args.frame})")
        page.wait_for_timeout(1500)  # the video seeks, the markers move
        markers = page.evaluate("window.__report.markerCount()")
        png = Path(tempfile.mkdtemp()) / "shot.png"
        page.screenshot(path=str(png))
        browser.close()
    server.shutdown()
    if errors or outside:
        raise SystemExit(f"page errors {errors}, requests leaving the machine {outside}")
    cv2.imwrite(str(args.out), cv2.imread(str(png)), [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"{markers} people on the map at frame {args.frame}; wrote {args.out}")


if __name__ == "__main__":
    main()
