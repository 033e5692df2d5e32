"""The annotation page: a few frames with head points a user adds and removes by clicking, and the
small local server that shows it and takes its Save.

One page serves both ways of working. Served (``crowdtrack annotate``), :class:`AnnotationServer`
answers on 127.0.0.1 only: the page at ``/``, the frames at ``/frames/000001.jpg``, and ``POST
/save`` with every frame's points, which it checks (:func:`parse_points`) and hands to the job's
save function; it writes nothing itself. Written to disk (``--no-serve``), the same page is opened
from ``file://``, where a page can show the images beside it but cannot write a file: its Save
downloads ``gt.txt``, which the user moves into the sequence's ``gt/`` folder.

The server refuses what a page on another site could send it: a request whose ``Host`` is not a
loopback name (DNS rebinding), and a save without the page's token in the ``X-Crowdtrack-Token``
header (a custom header, which another origin cannot send without a CORS preflight that is never
granted). The standard library's :mod:`http.server` is enough for one user on one machine, and adds
no dependency.
"""

from __future__ import annotations

import html
import json
import math
import re
import secrets
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from crowdtrack.errors import CrowdtrackError, InputError
from crowdtrack.viz.report import embed_json

STATIC = Path(__file__).parent / "static"
#: Where the page's script finds its data.
DATA_ID = "annotate-data"
#: The largest save request taken (a frame of 5,000 heads is about 200 kB of JSON).
MAX_BODY_BYTES = 64 * 1024 * 1024
#: The header that carries the page's token with a save.
TOKEN_HEADER = "X-Crowdtrack-Token"
#: The names a request may give this machine in its ``Host`` header.
_LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
#: What a saved point is called in error messages.
_WHAT = "the page's save request"


def render_page(data: Mapping[str, Any]) -> str:
    """The page's HTML: the template with its style, its script and ``data`` inlined (one file that
    works offline, served or opened from disk).

    Args:
        data: ``name``, ``width``, ``height`` (px), ``mode`` (``"server"`` or ``"file"``),
            ``token`` (server mode), ``folder`` (where saves go, for the page's messages) and
            ``frames``: one ``{"image": url, "source_frame": int, "points": [[x, y], ...]}`` per frame.

    >>> page = render_page({"name": "a<b", "width": 4, "height": 2, "mode": "file", "frames": []})
    >>> "<title>annotate a&lt;b</title>" in page, page.count("</script>")
    (True, 2)
    """
    template = (STATIC / "annotate.html").read_text(encoding="utf-8")
    script = (STATIC / "annotate.js").read_text(encoding="utf-8")
    if "</script" in script.lower():
        raise ValueError("annotate.js contains '</script', which would end the inline script early")
    parts = {"title": html.escape(f"annotate {data['name']}"), "script": script, "data": embed_json(dict(data)),
             "style": (STATIC / "annotate.css").read_text(encoding="utf-8"), "data_id": DATA_ID}
    # one pass over the template: text put in (a video named "{{script}}") is never read as a marker
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m.group(1)], template)


def parse_points(body: bytes, num_frames: int, width: int, height: int) -> list[np.ndarray]:
    """The points of every frame in a save request, ``{"frames": [[[x, y], ...], ...]}``.

    Args:
        body: the request's bytes (UTF-8 JSON).
        num_frames: frames the page shows; the request must hold one list per frame.
        width, height: the frames' size, px: a point must lie on the image, ``0 <= x <= width``.

    Returns:
        One (k, 2) float64 array of x, y (px) per frame.

    Raises:
        InputError: for anything else, naming the first thing wrong.

    >>> parse_points(b'{"frames": [[[1, 2.5]], []]}', 2, 10, 10)[0].tolist()
    [[1.0, 2.5]]
    """
    try:
        doc = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as err:  # JSONDecodeError is a ValueError
        raise InputError(_WHAT, f"not JSON ({err})") from None
    frames = doc.get("frames") if isinstance(doc, dict) else None
    if not isinstance(frames, list) or len(frames) != num_frames:
        raise InputError(_WHAT, f'expected {{"frames": [...]}} with {num_frames} lists of points')
    return [_frame_points(points, k, width, height) for k, points in enumerate(frames, start=1)]


def _frame_points(points: object, frame: int, width: int, height: int) -> np.ndarray:
    """(k, 2) array of one frame's ``[[x, y], ...]``, every point a finite number pair on the image."""
    if not isinstance(points, list):
        raise InputError(_WHAT, f"frame {frame}: expected a list of [x, y] points")
    xy = np.zeros((len(points), 2))
    for i, point in enumerate(points):
        if not (isinstance(point, list) and len(point) == 2 and all(_is_number(v) for v in point)):
            raise InputError(_WHAT, f"frame {frame}, point {i + 1}: expected [x, y] numbers, got {point!r:.60}")
        xy[i] = float(point[0]), float(point[1])
    off = ~((xy[:, 0] >= 0) & (xy[:, 0] <= width) & (xy[:, 1] >= 0) & (xy[:, 1] <= height))
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise InputError(_WHAT, f"frame {frame}, point {i + 1}: ({xy[i, 0]:g}, {xy[i, 1]:g}) is not on the "
                                f"{width} x {height} image")
    return xy


def _is_number(value: object) -> bool:
    """A JSON number that is a finite float (``true`` and huge integers are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


@dataclass(frozen=True, eq=False)
class PageContent:
    """What the server shows and where a save goes.

    Attributes:
        data: the page's data (:func:`render_page`; the server adds ``mode`` and ``token``).
        images: the frames' JPEG bytes by file name (``000001.jpg``), served at ``/frames/<name>``.
        save: called with one (k, 2) array per frame; returns what the page is told (JSON-able).
            It may raise :class:`~crowdtrack.errors.CrowdtrackError` or :class:`OSError`, which
            the page is told as well.
    """

    data: Mapping[str, Any]
    images: Mapping[str, bytes]
    save: Callable[[list[np.ndarray]], dict[str, Any]]


class AnnotationServer:
    """The page's HTTP server on 127.0.0.1, bound when made (so a port in use fails before any work).

    Run :meth:`serve_forever` (in a thread, or the main one until Ctrl+C) after :meth:`publish`,
    and :meth:`close` when done; it is also a context manager.

    Raises:
        OSError: when the port cannot be bound (in use, or reserved).
    """

    def __init__(self, port: int = 0) -> None:
        self._httpd = _Server(("127.0.0.1", port), _Handler)
        self._httpd.owner = self
        self.port = int(self._httpd.server_address[1])
        self.token = secrets.token_urlsafe(24)
        self._page: bytes | None = None
        self._content: PageContent | None = None
        self._lock = threading.Lock()

    @property
    def url(self) -> str:
        """The page's address, ``http://127.0.0.1:<port>/``."""
        return f"http://127.0.0.1:{self.port}/"

    def publish(self, content: PageContent) -> None:
        """Show ``content`` from now on."""
        data = {**content.data, "mode": "server", "token": self.token}
        self._page = render_page(data).encode("utf-8")
        self._content = content

    def serve_forever(self) -> None:
        """Answer requests until :meth:`shutdown` (from another thread) or Ctrl+C."""
        if self._content is None:
            raise RuntimeError("publish() the page before serving it")
        self._httpd.serve_forever(poll_interval=0.2)

    def shutdown(self) -> None:
        """Stop :meth:`serve_forever` (call it from another thread) and wait until it has stopped."""
        self._httpd.shutdown()

    def close(self) -> None:
        """Release the port (after :meth:`shutdown`, or when never served)."""
        self._httpd.server_close()

    def __enter__(self) -> AnnotationServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @staticmethod
    def allowed_host(host: str | None) -> bool:
        """Whether a request's ``Host`` header names this machine by its loopback name, not a DNS name
        rebound to it. Any port: an SSH tunnel (``ssh -L 9000:127.0.0.1:<port>``) says its own.

        >>> [AnnotationServer.allowed_host(h) for h in ("localhost:9000", "[::1]", "evil.example:80", None)]
        [True, True, False, False]
        """
        name, _, port = (host or "").rpartition(":")
        return (name if port.isdigit() else host or "") in _LOOPBACK_NAMES

    def page(self) -> bytes:
        """The page's HTML (after :meth:`publish`)."""
        assert self._page is not None
        return self._page

    def image(self, name: str) -> bytes | None:
        """A frame's JPEG bytes by file name, or None."""
        assert self._content is not None
        return self._content.images.get(name)

    def save(self, body: bytes) -> tuple[HTTPStatus, dict[str, Any]]:
        """Check and save one request's points; the status and the JSON answer for the page."""
        content = self._content
        assert content is not None
        data = content.data
        try:
            points = parse_points(body, len(data["frames"]), int(data["width"]), int(data["height"]))
        except InputError as err:
            return HTTPStatus.BAD_REQUEST, {"error": str(err)}
        with self._lock:  # two saves at once would interleave their files
            try:
                return HTTPStatus.OK, content.save(points)
            except (CrowdtrackError, OSError) as err:
                return HTTPStatus.INTERNAL_SERVER_ERROR, {"error": str(err)}


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    owner: AnnotationServer


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "crowdtrack-annotate"

    def log_message(self, format: str, *args: object) -> None:
        """Silent: the terminal shows the URL and the saves, not an access log."""

    def do_GET(self) -> None:
        owner = self.server.owner
        if not owner.allowed_host(self.headers.get("Host")):
            self._send(HTTPStatus.MISDIRECTED_REQUEST, b"unknown host", "text/plain")
            return
        path = urlsplit(self.path).path
        if path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, owner.page(), "text/html; charset=utf-8")
            return
        image = owner.image(path.removeprefix("/frames/")) if path.startswith("/frames/") else None
        if image is None:
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        else:
            self._send(HTTPStatus.OK, image, "image/jpeg")

    def do_POST(self) -> None:
        owner = self.server.owner
        refused = self._refusal(owner)
        if refused is not None:
            self._json(refused[0], {"error": refused[1]})
            return
        length = int(self.headers["Content-Length"])
        self._json(*owner.save(self.rfile.read(length)))

    def _refusal(self, owner: AnnotationServer) -> tuple[HTTPStatus, str] | None:
        """Why a save request is refused, or None."""
        if not owner.allowed_host(self.headers.get("Host")):
            return HTTPStatus.MISDIRECTED_REQUEST, "unknown host"
        if urlsplit(self.path).path != "/save":
            return HTTPStatus.NOT_FOUND, "not found"
        if not secrets.compare_digest(self.headers.get(TOKEN_HEADER, ""), owner.token):
            return HTTPStatus.FORBIDDEN, "missing or wrong token: reload the page from the address the command printed"
        length = self.headers.get("Content-Length", "")
        if not length.isdigit():
            return HTTPStatus.LENGTH_REQUIRED, "no Content-Length"
        if int(length) > MAX_BODY_BYTES:
            return HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"more than {MAX_BODY_BYTES} bytes"
        return None

    def _json(self, status: HTTPStatus, doc: dict[str, Any]) -> None:
        self._send(status, json.dumps(doc).encode("utf-8"), "application/json")

    def _send(self, status: HTTPStatus, body: bytes, kind: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

