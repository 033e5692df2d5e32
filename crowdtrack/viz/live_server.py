"""The live page's web server: Starlette on uvicorn, in a thread of the tracking process.

Routes (each behind the token when one is set: ``?token=T`` or ``Authorization: Bearer T``; without
it, 401 and nothing else):

- ``GET /``: the page (:mod:`crowdtrack.viz.live_page`, everything inlined: it works offline);
- ``GET /state``: the current state as JSON;
- ``GET /events``: server-sent events, the current state first (with the chart's history and the
  latest frame), then every update: a state after each frame (the default event), the frame's
  JPEG now and then (``image`` events).

Each viewer has a slot of one update: a new update replaces one not yet sent, so a viewer on a slow
connection misses updates (its socket's buffer full, its sender waits) while the tracker, which
only fills slots, never waits for anyone.

The listening socket is bound by :func:`bind` before any tracking starts, so a port in use is a
clear error rather than a crash minutes into a run.
"""

from __future__ import annotations

import asyncio
import hmac
import socket
import threading
from collections.abc import Callable
from urllib.parse import parse_qs

from crowdtrack.errors import ConfigError

#: A comment line sent to an idle viewer this often, s, so proxies keep the connection.
KEEPALIVE_S = 15.0


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: a free one).

    Raises:
        ConfigError: the address cannot be bound (in use, not this machine's, no permission).
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(128)
    except OSError as err:
        sock.close()
        raise ConfigError("--serve", f"cannot listen on {host}:{port} ({err.strerror or err})") from None
    sock.setblocking(False)
    return sock


#: The kinds of update, in the order a viewer is sent them: the state, then the frame's picture.
EVENTS = ("message", "image")


class _Viewer:
    """One connected page: the update of each kind waiting for it (latest wins) and the event that wakes it."""

    __slots__ = ("slots", "wake", "dropped")

    def __init__(self) -> None:
        self.slots: dict[str, str] = {}
        self.wake = asyncio.Event()
        self.dropped = 0


class LiveServer:
    """Serves the page, the state and the events of a live run.

    Args:
        sock: a socket from :func:`bind`.
        page: the page's HTML.
        state: the current state as JSON (``/state``); ``state(True)`` adds what a new viewer needs.
        token: the token every request must carry (None: none, for a loopback address).
    """

    def __init__(self, sock: socket.socket, page: str, state: Callable[[bool], str], token: str | None) -> None:
        self.sock, self.page, self.state, self.token = sock, page, state, token
        self.port = sock.getsockname()[1]
        self._viewers: set[_Viewer] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closing = False
        self._server: object | None = None
        self._thread: threading.Thread | None = None
        self.refused = 0

    # ---------- what the tracker's thread calls ----------

    def viewers(self) -> int:
        """Pages connected now."""
        return len(self._viewers)

    def publish(self, text: str, event: str = "message") -> None:
        """Hand one update (``message``: a state; ``image``: a frame) to every viewer, from any thread;
        never blocks."""
        loop = self._loop
        if loop is not None and self._viewers:
            loop.call_soon_threadsafe(self._fill, text, event)

    def _fill(self, text: str, event: str) -> None:
        for viewer in self._viewers:
            viewer.dropped += event in viewer.slots
            viewer.slots[event] = text
            viewer.wake.set()

    # ---------- the app ----------

    def _authorised(self, scope: dict) -> bool:
        if self.token is None:
            return True
        given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [""])[0]
        for name, value in scope.get("headers", []):
            if name == b"authorization" and value[:7].lower() == b"bearer ":
                given = value[7:].decode("latin-1").strip()
        return hmac.compare_digest(given.encode(), self.token.encode())

    def app(self) -> Callable:
        """The ASGI application: the token check around the Starlette routes."""
        from starlette.applications import Starlette
        from starlette.responses import HTMLResponse, PlainTextResponse, Response, StreamingResponse
        from starlette.routing import Route

        async def page(request: object) -> Response:
            return HTMLResponse(self.page, headers={"Cache-Control": "no-store"})

        async def state(request: object) -> Response:
            return Response(self.state(False), media_type="application/json", headers={"Cache-Control": "no-store"})

        async def events(request: object) -> Response:
            return StreamingResponse(self._events(), media_type="text/event-stream",
                                     headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})

        routes = Starlette(routes=[Route("/", page), Route("/state", state), Route("/events", events)])
        refuse = PlainTextResponse("401: this server needs its token (?token=... or Authorization: Bearer ...)\n",
                                   status_code=401, headers={"WWW-Authenticate": "Bearer"})

        async def guarded(scope: dict, receive: Callable, send: Callable) -> None:
            if scope["type"] in ("http", "websocket") and not self._authorised(scope):
                self.refused += 1
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008})
                    return
                await refuse(scope, receive, send)
                return
            await routes(scope, receive, send)

        return guarded

    async def _events(self):  # noqa: ANN202 (an async generator of SSE text)
        viewer = _Viewer()
        self._viewers.add(viewer)
        try:
            yield f"data: {self.state(True)}\n\n"
            while not self._closing:
                try:
                    await asyncio.wait_for(viewer.wake.wait(), KEEPALIVE_S)
                except TimeoutError:
                    yield ": keepalive\n\n"
                    continue
                viewer.wake.clear()
                for event in EVENTS:
                    text = viewer.slots.pop(event, None)
                    if text is not None:
                        yield ("" if event == "message" else f"event: {event}\n") + f"data: {text}\n\n"
        finally:
            self._viewers.discard(viewer)

    # ---------- running ----------

    def start(self, timeout_s: float = 10.0) -> None:
        """Serve from a daemon thread; returns once the server accepts connections."""
        import uvicorn

        config = uvicorn.Config(self.app(), log_level="warning", access_log=False, timeout_graceful_shutdown=2,
                                lifespan="off")
        server = uvicorn.Server(config)
        self._server = server

        def run() -> None:
            async def serve() -> None:
                self._loop = asyncio.get_running_loop()
                await server.serve(sockets=[self.sock])

            asyncio.run(serve())

        self._thread = threading.Thread(target=run, name="crowdtrack-live-server", daemon=True)
        self._thread.start()
        waited = 0.0
        while not server.started and self._thread.is_alive() and waited < timeout_s:
            threading.Event().wait(0.02)
            waited += 0.02
        if not server.started:
            raise ConfigError("--serve", "the live server did not start")

    def stop(self) -> None:
        """End every event stream and stop serving."""
        self._closing = True
        loop = self._loop
        if loop is not None:
            def wake_all() -> None:
                for viewer in self._viewers:
                    viewer.wake.set()

            loop.call_soon_threadsafe(wake_all)
        if self._server is not None:
            self._server.should_exit = True  # type: ignore[attr-defined]
        if self._thread is not None:
            self._thread.join(5.0)
        self.sock.close()
