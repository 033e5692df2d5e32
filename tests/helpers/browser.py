"""Chromium for the page tests: the browser fixture, a folder served over http, a recorded visit.

The browser is Debian's /usr/bin/chromium, headless, driven by Playwright. A test that needs it is
skipped only where the browser or Playwright is missing and CI is not set; on CI a missing browser
fails, so the page tests never pass silently there (``.ci/run`` installs Debian's chromium). The
``browser`` fixture is registered for every test module in ``tests/conftest.py``.
"""

from __future__ import annotations

import functools
import http.server
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
#: Root in a container with no network: no sandbox, no GPU, nothing that phones home.
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
LOCAL_HOSTS = ("127.0.0.1", "localhost")


def unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason}, and CI is set: the browser tests must run there (.ci/run installs chromium)")
    pytest.skip(f"{reason} (set CI to make this a failure)")


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if not CHROMIUM.exists():
        unavailable(f"{CHROMIUM} is missing (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        unavailable("playwright is not installed (pip install -e '.[dev]')")
    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        yield chromium
        chromium.close()


@contextmanager
def served(folder: Path) -> Iterator[str]:
    """An http://127.0.0.1 URL of the folder, served from a thread."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:
            """Silent: the test output is no place for an access log."""

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


class Visit:
    """A page with every request recorded, those leaving the machine aborted, and page errors kept."""

    #: What the page sets once it is drawn, and the window it is opened in (other pages' tests change them).
    READY = "window.__mapReady === true"
    VIEWPORT = {"width": 1400, "height": 900}

    def __init__(self, browser: object, url: str, **options: object) -> None:
        self.page = browser.new_page(viewport=self.VIEWPORT, **options)
        self.errors: list[str] = []
        self.outside: list[str] = []
        self.page.on("pageerror", lambda err: self.errors.append(str(err)))
        self.page.route("**/*", self._route)
        self.page.goto(url)
        self.page.wait_for_function(self.READY, timeout=15000)

    def _route(self, route: object) -> None:
        url = urlsplit(route.request.url)
        if url.scheme in ("file", "data", "blob") or url.hostname in LOCAL_HOSTS:
            route.continue_()
        else:
            self.outside.append(route.request.url)
            route.abort()

    def eval(self, script: str, arg: object = None) -> object:
        return self.page.evaluate(script, arg)

    def markers(self) -> np.ndarray:
        return np.array(self.eval("window.__report.markerLatLngs()")).reshape(-1, 2)

    def close(self) -> None:
        self.page.close()
