"""The live monitor of ``crowdtrack track --serve``: every frame's people on the map, counts, alerts.

:class:`LiveMonitor` is the online loop's ``on_frame`` observer (:func:`crowdtrack.jobs._online.run`).
After each frame it takes what the tracker shows now (not the settled ``tracks.txt``, which is
``lag_s`` late), puts those points on the ground with that frame's telemetry pose (the functions
``crowdtrack geo`` uses: :mod:`crowdtrack.geo.georef`), measures each zone's occupancy and density
and each line's crossings and flow (:mod:`crowdtrack.geo.live_counts`), steps the alert rules of
the lines/zones file (:mod:`crowdtrack.geo.alerts`) and hands the new state, as one JSON text, to
the server (:mod:`crowdtrack.viz.live_server`), which pushes it to every viewer.

Two alerts need no rule: a live source that sends no frame for ``stall_s`` (``source``), and a
frame beyond the telemetry (``telemetry``). Every alert raised or cleared is appended to
``alerts.jsonl`` in the run's folder (one JSON object a line, flushed at once) and, with a webhook,
POSTed from a thread of its own (:class:`Webhook`): a dead webhook never slows or stops the run.

The tracker pays little for it: the mapping and counting cost in proportion to the people in view;
the JPEG of the frame is made only while someone watches, at most ``jpeg_fps`` a second, in a
thread of its own (sent as an ``image`` event).
"""

from __future__ import annotations

import base64
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.geo.alerts import AlertEvent, AlertRule, AlertWatch
from crowdtrack.geo.georef import lon_lat
from crowdtrack.geo.live_counts import LiveLine
from crowdtrack.jobs._live_geo import LiveGeo, live_geo
from crowdtrack.jobs._webhook import Webhook
from crowdtrack.types import TrackedPoints

#: Addresses that only this machine reaches: served there without a token.
LOOPBACK = ("127.0.0.1", "localhost", "::1")
#: Points of the in-view chart kept for a viewer who joins late (one per frame).
HISTORY = 1500
#: Alerts (raised and cleared) kept in the state.
RECENT_ALERTS = 50


@dataclass(frozen=True, slots=True)
class LiveRequest:
    """How to serve a run live.

    Attributes:
        host, port: where to listen (``127.0.0.1`` by default: this machine only).
        token: required on every request (``?token=`` or ``Authorization: Bearer``); None on a
            loopback address serves without one, elsewhere one is made (:func:`serve_token`).
        linger_s: keep serving this long after the source ends and the report is written.
        webhook: an http(s) URL every alert is POSTed to, as JSON.
        jpeg_fps: frames a second sent to the page as JPEG (the tracks are drawn by the page).
        jpeg_width: the JPEG's width at most, px.
        stall_s: a live source that sends nothing for this long raises the ``source`` alert.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    token: str | None = None
    linger_s: float = 0.0
    webhook: str | None = None
    jpeg_fps: float = 5.0
    jpeg_width: int = 960
    stall_s: float = 3.0

    def __post_init__(self) -> None:
        if not (0 <= self.port <= 65535):
            raise ConfigError("--serve", f"port must be in 0..65535, got {self.port}")
        if not (math.isfinite(self.linger_s) and 0 <= self.linger_s <= 86_400):
            raise ConfigError("--linger", f"must be a finite number of seconds in [0, 86400], got {self.linger_s}")
        if self.token is not None and (len(self.token) < 8 or not self.token.isprintable() or " " in self.token):
            raise ConfigError("--token", "must be at least 8 printable characters without spaces")
        if self.webhook is not None and not self.webhook.lower().startswith(("http://", "https://")):
            raise ConfigError("--alert-webhook", f"must be an http:// or https:// URL, got {self.webhook!r}")
        if not (0 < self.jpeg_fps <= 60) or self.jpeg_width < 16 or not (0 < self.stall_s <= 3600):
            raise ConfigError("live", "jpeg_fps in (0, 60], jpeg_width >= 16 and stall_s in (0, 3600]")

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach the server."""
        return self.host in LOOPBACK or self.host.startswith("127.")


def parse_serve(text: str) -> tuple[str, int]:
    """``--serve [HOST:]PORT`` as (host, port); an IPv6 host in brackets (``[::1]:8000``).

    >>> parse_serve("8000"), parse_serve("0.0.0.0:8080"), parse_serve("[::1]:9000")
    (('127.0.0.1', 8000), ('0.0.0.0', 8080), ('::1', 9000))
    """
    host, _, port = text.rpartition(":")
    host = host.strip("[]") or "127.0.0.1"
    if not port.isdigit() or not 0 <= int(port) <= 65535 or any(c.isspace() for c in host):
        raise ConfigError("--serve", f"must be [HOST:]PORT with a port in 0..65535, got {text!r}")
    return host, int(port)


def serve_token(request: LiveRequest) -> str | None:
    """The token the server checks: the one given, a new random one off the loopback, else none."""
    import secrets

    if request.token is not None:
        return request.token
    return None if request.loopback else secrets.token_urlsafe(18)


def _people(ids: np.ndarray, xy: np.ndarray, coasting: np.ndarray, lonlat: np.ndarray | None) -> list[dict]:
    """The page's people: id, pixel position, coasting, and [lon, lat] where the ray met the ground."""
    people = []
    for k in range(len(ids)):
        person = {"id": int(ids[k]), "x": round(float(xy[k, 0]), 1), "y": round(float(xy[k, 1]), 1),
                  "coasting": bool(coasting[k])}
        if lonlat is not None and np.isfinite(lonlat[k]).all():
            person["lon"], person["lat"] = round(float(lonlat[k, 0]), 7), round(float(lonlat[k, 1]), 7)
        people.append(person)
    return people


class LiveMonitor:
    """The live state of one run, updated by the tracker's thread and read by the server's.

    Args:
        out_dir: the run's folder (``alerts.jsonl`` goes there).
        request: how to serve.
        fps: the source's frame rate (video time of frame k is ``(k - 1) / fps``).
        live_source: the source is a stream (its silence is an alert).
        geo: the map's poses, zones and lines (None: image positions only).
        lines: the counting lines in ENU metres (with ``geo``).
        rules: the alert thresholds of the lines/zones file.
        log: where warnings go (a failing webhook).
        title: the page's title.
    """

    def __init__(self, out_dir: Path, request: LiveRequest, fps: float, *, live_source: bool = False,
                 geo: LiveGeo | None = None, lines: tuple[LiveLine, ...] = (), rules: tuple[AlertRule, ...] = (),
                 log: Callable[[str], None] | None = None, title: str = "crowdtrack live") -> None:
        self.out_dir, self.request, self.fps, self.live_source = out_dir, request, fps or 25.0, live_source
        self.geo, self.lines, self.title = geo, lines, title
        self.log = log or (lambda text: None)
        self.watches = [AlertWatch(r) for r in rules]
        self.webhook = Webhook(request.webhook, self.log) if request.webhook else None
        self.alerts_path = out_dir / "alerts.jsonl"
        self._alerts_file = open(self.alerts_path, "a", encoding="utf-8")  # noqa: SIM115 (open for the run)
        self._lock = threading.Lock()
        self.publish: Callable[..., None] | None = None  # publish(text, event="message"), set by the server
        self.viewers: Callable[[], int] = lambda: 0  # set by the server
        self.history: deque[list] = deque(maxlen=HISTORY)
        self.recent: deque[dict] = deque(maxlen=RECENT_ALERTS)
        self.active: dict[str, dict] = {}
        self.unique = 0
        self.frame = 0
        self.image: dict | None = None
        self._last_rgb: np.ndarray | None = None  # the latest frame (a reference, not a copy), for a new viewer
        self.frame_size: list[int] | None = None  # [width, height]
        self._last_jpeg = -math.inf
        self._last_frame_at = time.monotonic()
        self.stalled = False
        self.finished = False
        self._state: dict = self._base_state()
        self._stop = threading.Event()
        self._watchdog = threading.Thread(target=self._watch_source, name="crowdtrack-live-watchdog", daemon=True)
        self._watchdog.start()
        self._to_encode: tuple[int, np.ndarray] | None = None  # the frame waiting for its JPEG (latest wins)
        self._encode_ready = threading.Condition()
        self._encoder = threading.Thread(target=self._encode_frames, name="crowdtrack-live-jpeg", daemon=True)
        self._encoder.start()

    # ---------- the tracker's side ----------

    def on_frame(self, index: int, shown: TrackedPoints, settled: list[TrackedPoints], rgb: np.ndarray | None) -> None:
        """The online loop's observer: the new state after frame ``index``, pushed to the viewers (``rgb``
        None: no picture, as for a run folder watched by ``crowdtrack serve``)."""
        processed_ms = time.time() * 1e3
        self._last_frame_at = time.monotonic()
        time_s = (index - 1) / self.fps
        ids = np.asarray(shown.id, dtype=np.int64)
        if len(ids):
            self.unique = max(self.unique, int(ids.max()))
        events: list[tuple[AlertEvent | dict, dict | None]] = []
        if self.stalled:
            self.stalled = False
            events.append((self._system("source", "cleared", 0.0, "frames arrive again"), None))
        people, geo_part = self._map(index, time_s, shown, ids, events)
        with self._lock:
            self.frame = index
            self.history.append([index, len(ids)])
            if rgb is not None:
                self._last_rgb, self.frame_size = rgb, [int(rgb.shape[1]), int(rgb.shape[0])]
                self._hand_to_encoder(index, rgb)
            state = {**self._base_state(), "frame": index, "time_s": round(time_s, 3), "processed_ms": processed_ms,
                     "in_view": len(ids), "unique": self.unique, "people": people, **geo_part,
                     "size": self.frame_size}
            self._state = state
        for event, position in events:
            self._record(event, index, time_s, position)
        self._push()

    def _map(self, index: int, time_s: float, shown: TrackedPoints, ids: np.ndarray,
             events: list) -> tuple[list, dict]:
        """The people of one frame (image and map positions), the zones, lines and drone, and the
        rules' events."""
        xy = np.asarray(shown.xy, dtype=float).reshape(-1, 2)
        if self.geo is None:
            return _people(ids, xy, shown.coasting, None), {}
        en = self.geo.map(index, xy)
        gap = self.active.get("telemetry") is not None
        if en is None and not gap:
            events.append((self._system("telemetry", "raised", 1.0, f"no telemetry for frame {index}"), None))
        elif en is not None and gap:
            events.append((self._system("telemetry", "cleared", 0.0, "telemetry again"), None))
        lonlat = lon_lat(en, self.geo.poses.origin_lat, self.geo.poses.origin_lon) if en is not None else None
        zones, lines, values = self._measure(index, time_s, ids, en)
        for watch in self.watches:
            rule = watch.rule
            event = watch.update(values.get((rule.kind, rule.name, rule.metric), math.nan), time_s)
            if event is not None:
                events.append((event, self._position(rule)))
        return _people(ids, xy, shown.coasting, lonlat), {
            "zones": zones, "lines": lines, "drone": self._drone(index),
            "origin": {"lat": self.geo.poses.origin_lat, "lon": self.geo.poses.origin_lon}}

    def _measure(self, index: int, time_s: float, ids: np.ndarray, en: np.ndarray | None
                 ) -> tuple[list, list, dict[tuple[str, str, str], float]]:
        """Each zone's occupancy and density and each line's counts now, for the page and the rules
        (NaN values where the frame has no telemetry)."""
        assert self.geo is not None
        values: dict[tuple[str, str, str], float] = {}
        zones, lines = [], []
        for zone, ring in zip(self.geo.zones, self.geo.zone_rings, strict=True):
            occupancy = zone.occupancy(en) if en is not None else math.nan
            density = occupancy / zone.area_m2
            values[("zone", zone.name, "occupancy")] = occupancy
            values[("zone", zone.name, "density_per_m2")] = density
            zones.append({"name": zone.name, "ring": ring, "area_m2": round(zone.area_m2, 1),
                          "occupancy": None if math.isnan(occupancy) else occupancy,
                          "density_per_m2": None if math.isnan(density) else round(density, 4)})
        for line, coords in zip(self.lines, self.geo.line_coords, strict=True):
            if en is not None:
                line.update(index, time_s, ids, en)
                line.forget(set(ids.tolist()))
            flow = line.flow_per_min(time_s)
            values[("line", line.name, "flow_per_min")] = flow if en is not None else math.nan
            lines.append({"name": line.name, "coords": coords, "in": line.in_total, "out": line.out_total,
                          "flow_per_min": round(flow, 2)})
        return zones, lines, values

    def _drone(self, index: int) -> dict | None:
        """The drone's position, height, heading and footprint at frame ``index`` (None beyond the
        telemetry)."""
        geo = self.geo
        if geo is None or not 1 <= index <= len(geo.poses):
            return None
        p = geo.poses.pose(index)
        return {"lat": round(float(geo.drone_lat[index - 1]), 7), "lon": round(float(geo.drone_lon[index - 1]), 7),
                "alt_m": round(float(p.alt_m), 1), "heading_deg": round(float(p.heading_deg), 1),
                "footprint": np.round(geo.footprints_lonlat[index - 1], 7).tolist()}

    def _position(self, rule: AlertRule) -> dict | None:
        """Where an alert is: the zone's centroid of vertices or the line's middle, [lat, lon]."""
        if self.geo is None:
            return None
        if rule.kind == "zone":
            ring = next(r for z, r in zip(self.geo.zones, self.geo.zone_rings, strict=True) if z.name == rule.name)
        else:
            ring = next(c for ln, c in zip(self.lines, self.geo.line_coords, strict=True) if ln.name == rule.name)
        lon, lat = np.mean(np.asarray(ring, dtype=float), axis=0)
        return {"lat": round(float(lat), 7), "lon": round(float(lon), 7)}

    def _hand_to_encoder(self, index: int, rgb: np.ndarray) -> None:
        """Give the frame to the JPEG thread, while someone watches and at most ``jpeg_fps`` a second (the
        tracker does not wait for the encoding)."""
        now = time.monotonic()
        if self.viewers() == 0 or now - self._last_jpeg < 1.0 / self.request.jpeg_fps:
            return
        self._last_jpeg = now
        with self._encode_ready:
            self._to_encode = (index, rgb)
            self._encode_ready.notify()

    def _encode_frames(self) -> None:
        """The JPEG thread: encode the latest frame handed over and send it to the viewers (an ``image``
        event)."""
        while not self._stop.is_set():
            with self._encode_ready:
                while self._to_encode is None and not self._stop.is_set():
                    self._encode_ready.wait(0.5)
                item, self._to_encode = self._to_encode, None
            if item is None:
                continue
            image = self._jpeg(*item)
            with self._lock:
                if self.image is None or image["frame"] >= self.image["frame"]:
                    self.image = image
            if self.publish is not None and self.viewers() > 0:
                self.publish(json.dumps(image), "image")

    def _jpeg(self, index: int, rgb: np.ndarray) -> dict:
        """The frame as a base64 JPEG, at most ``jpeg_width`` wide."""
        import cv2

        scale = min(1.0, self.request.jpeg_width / rgb.shape[1])
        small = rgb if scale == 1.0 else cv2.resize(rgb, (round(rgb.shape[1] * scale), round(rgb.shape[0] * scale)),
                                                    interpolation=cv2.INTER_AREA)
        ok, data = cv2.imencode(".jpg", np.ascontiguousarray(small[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 75])
        return {"frame": index, "jpeg": base64.b64encode(data.tobytes()).decode("ascii") if ok else ""}

    # ---------- alerts ----------

    def _system(self, name: str, state: str, value: float, note: str) -> dict:
        return {"kind": name, "name": name, "metric": "stalled" if name == "source" else "missing", "state": state,
                "value": value, "threshold": 1.0 if name == "telemetry" else self.request.stall_s, "note": note}

    def _record(self, event: AlertEvent | dict, frame: int, time_s: float, position: dict | None) -> None:
        """Append one raised or cleared alert to ``alerts.jsonl``, the state and the webhook."""
        if isinstance(event, AlertEvent):
            rule = event.rule
            body = {"kind": rule.kind, "name": rule.name, rule.kind: rule.name, "metric": rule.metric,
                    "state": event.state, "value": round(event.value, 4), "threshold": rule.threshold,
                    "for_s": rule.for_s}
            key = f"{rule.kind}:{rule.name}:{rule.metric}"
        else:
            body, key = dict(event), event["kind"]
        body.update({"time_utc": datetime.now(UTC).isoformat(timespec="milliseconds"), "frame": frame,
                     "video_time_s": round(time_s, 3), "position": position})
        with self._lock:
            if body["state"] == "raised":
                self.active[key] = body
            else:
                self.active.pop(key, None)
            self.recent.append(body)
            self._alerts_file.write(json.dumps(body) + "\n")
            self._alerts_file.flush()
        if self.webhook is not None:
            self.webhook.post(body)

    def _watch_source(self) -> None:
        """A live source silent for ``stall_s`` raises the ``source`` alert (cleared by the next frame)."""
        while not self._stop.wait(0.25):
            silent = time.monotonic() - self._last_frame_at
            if self.live_source and not self.finished and not self.stalled and silent > self.request.stall_s:
                self.stalled = True
                self._record(self._system("source", "raised", round(silent, 1),
                                          f"no frame from the source for {silent:.0f} s"), self.frame,
                             max(self.frame - 1, 0) / self.fps, None)
                self._push()

    # ---------- the server's side ----------

    def _base_state(self) -> dict:
        return {"title": self.title, "frame": self.frame, "time_s": 0.0, "in_view": 0, "unique": self.unique,
                "fps": self.fps, "finished": self.finished, "source": "stalled" if self.stalled else "ok",
                "people": [], "zones": [], "lines": [], "drone": None}

    def state(self, with_history: bool = False) -> dict:
        """The current state: what ``GET /state`` returns and what a new viewer gets first."""
        with self._lock:
            doc = {**self._state, "finished": self.finished, "source": "stalled" if self.stalled else "ok",
                   "alerts": list(self.active.values()), "recent_alerts": list(self.recent)}
            if with_history:
                doc["history"] = list(self.history)
                if self._last_rgb is not None and (self.image is None or self.image["frame"] != self.frame):
                    self.image = self._jpeg(self.frame, self._last_rgb)  # a viewer joining sees the frame now
                doc["image"] = self.image
        return doc

    def state_json(self, with_history: bool = False) -> str:
        """:meth:`state` as JSON text."""
        return json.dumps(self.state(with_history))

    def _push(self) -> None:
        if self.publish is None or self.viewers() == 0:
            return
        doc = self.state()
        doc["history_point"] = [doc["frame"], doc["in_view"]]
        self.publish(json.dumps(doc))

    def finish(self, note: str | None = None) -> None:
        """The source has ended (and the report is written): say so to the viewers."""
        self.finished = True
        with self._lock:
            self._state = {**self._state, "note": note}
        self._push()

    def close(self) -> None:
        """Stop the watchdog, send the webhook's queue and close ``alerts.jsonl``."""
        self._stop.set()
        with self._encode_ready:
            self._encode_ready.notify()
        self._watchdog.join(2.0)
        self._encoder.join(2.0)
        if self.webhook is not None:
            self.webhook.close()
        with self._lock:
            self._alerts_file.close()


@dataclass(frozen=True, slots=True, eq=False)
class LivePlan:
    """What the live monitor of one run needs, read and checked before the first frame."""

    request: LiveRequest
    sock: object  # the bound listening socket
    token: str | None
    geo: LiveGeo | None
    lines: tuple[object, ...]  # CountingLine
    rules: tuple[AlertRule, ...]
    live_source: bool
    fps: float
    title: str

    @property
    def url(self) -> str:
        """The page's address, with the token."""
        host = f"[{self.request.host}]" if ":" in self.request.host else self.request.host
        port = self.sock.getsockname()[1]  # type: ignore[attr-defined]
        return f"http://{host}:{port}/" + (f"?token={self.token}" if self.token else "")


def plan_live(request: LiveRequest, source: str, frames: object, telemetry: Path | None, geo: object,
              unmapped: str | None, note: Callable[[str], None]) -> LivePlan:
    """Bind the server's socket, read the lines/zones file's alerts and the flight's poses: every
    problem is found here, before any work.

    Args:
        frames: the run's ``FrameSource``.
        geo: the run's ``GeoRequest`` (camera, options, lines).
        unmapped: why the tracks cannot go on the map (then neither can the live points).
    """
    from crowdtrack.io.zones import read_lines_and_zones
    from crowdtrack.viz.live_server import bind

    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError:
        raise ConfigError("--serve", "the live server needs starlette and uvicorn: pip install 'crowdtrack[live]'"
                          ) from None
    shapes = read_lines_and_zones(geo.lines) if geo.lines is not None else None  # type: ignore[attr-defined]
    live_map = None
    if telemetry is not None and not unmapped:
        live_map = live_geo(source, telemetry, geo.camera, geo.options, shapes,  # type: ignore[attr-defined]
                            frames.frame_count, frames.fps, frames.size, geo.lines)  # type: ignore[attr-defined]
    elif shapes is not None and shapes.alerts:
        note("warning: the alerts of --lines need the people on the map (--telemetry and a camera); they will not "
             "be raised")
    sock = bind(request.host, request.port)
    return LivePlan(request, sock, serve_token(request), live_map, shapes.lines if shapes and live_map else (),
                    shapes.alerts if shapes and live_map else (), bool(frames.live),  # type: ignore[attr-defined]
                    float(frames.fps or 25.0), f"crowdtrack live: {frames.name}")  # type: ignore[attr-defined]


class LiveSession:
    """The monitor and its server for one run: :meth:`open` before the first frame, :meth:`close`
    after the report (lingering first when the run ended well)."""

    def __init__(self, plan: LivePlan, out_dir: Path, note: Callable[[str], None],
                 stop: Callable[[], bool] | None = None) -> None:
        from crowdtrack.viz.live_page import render_live_page
        from crowdtrack.viz.live_server import LiveServer

        self.plan, self.note, self.stop = plan, note, stop
        origin = (plan.geo.poses.origin_lat, plan.geo.poses.origin_lon) if plan.geo is not None else (0.0, 0.0)
        lines = tuple(LiveLine(ln.name, *ln.enu(*origin)) for ln in plan.lines)  # type: ignore[attr-defined]
        self.monitor = LiveMonitor(out_dir, plan.request, plan.fps, live_source=plan.live_source, geo=plan.geo,
                                   lines=lines, rules=plan.rules, log=note, title=plan.title)
        self.server = LiveServer(plan.sock, render_live_page(plan.title, plan.token),  # type: ignore[arg-type]
                                 self.monitor.state_json, plan.token)
        self.monitor.publish, self.monitor.viewers = self.server.publish, self.server.viewers
        self.server.start()
        note(f"live: {plan.url}" + ("" if plan.request.loopback else " (the token is required: keep it to those "
                                                                        "who may watch)"))

    def close(self, ended_well: bool) -> None:
        """Tell the viewers the run is over, keep serving ``linger_s`` when it ended well, then stop."""
        try:
            self.monitor.finish("the flight has ended" if ended_well else "the run stopped")
            linger = self.plan.request.linger_s
            if ended_well and linger > 0:
                self.note(f"live: serving {linger:g} s more (--linger; Ctrl-C ends it)")
                end = time.monotonic() + linger
                while time.monotonic() < end and not (self.stop is not None and self.stop()):
                    time.sleep(min(0.2, max(end - time.monotonic(), 0.0)))
        finally:
            self.server.stop()
            self.monitor.close()
