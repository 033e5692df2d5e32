"""The live server and monitor without the tracker: the token, /state, the event stream, slow viewers,
alerts.jsonl, the webhook, and a source that goes silent."""

from __future__ import annotations

import http.client
import http.server
import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from crowdtrack.errors import ConfigError  # noqa: E402
from crowdtrack.geo.alerts import AlertRule  # noqa: E402
from crowdtrack.geo.camera import Intrinsics  # noqa: E402
from crowdtrack.geo.georef import FramePoses, footprints, lon_lat  # noqa: E402
from crowdtrack.geo.live_counts import LiveZone  # noqa: E402
from crowdtrack.jobs.live import LiveGeo, LiveMonitor, LiveRequest, parse_serve, serve_token  # noqa: E402
from crowdtrack.types import TrackedPoints  # noqa: E402
from crowdtrack.viz.live_page import render_live_page  # noqa: E402
from crowdtrack.viz.live_server import LiveServer, bind  # noqa: E402
from tests.helpers.webhook import Webhook  # noqa: E402


def _get(port: int, path: str, headers: dict | None = None) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", path, headers=headers or {})
    response = conn.getresponse()
    body = response.read()
    conn.close()
    return response.status, body


@contextmanager
def serving(state: dict, host: str = "127.0.0.1", token: str | None = None) -> Iterator[LiveServer]:
    server = LiveServer(bind(host, 0), "<html>page</html>", lambda full: json.dumps({**state, "full": full}), token)
    server.start()
    try:
        yield server
    finally:
        server.stop()


def test_off_the_loopback_every_request_needs_the_token() -> None:
    token = "t0ken-for-the-test"
    with serving({"frame": 3}, host="0.0.0.0", token=token) as server:
        port = server.port
        for path in ("/", "/state", "/events"):
            status, body = _get(port, path)
            assert status == 401 and b"token" in body
        assert _get(port, "/state?token=wrong-token")[0] == 401
        assert _get(port, "/state", {"Authorization": "Bearer nope"})[0] == 401
        status, body = _get(port, f"/state?token={token}")
        assert status == 200 and json.loads(body) == {"frame": 3, "full": False}
        assert _get(port, "/state", {"Authorization": f"Bearer {token}"})[0] == 200
        assert _get(port, f"/?token={token}") == (200, b"<html>page</html>")
        assert server.refused == 5


def test_a_token_is_made_off_the_loopback_and_none_is_needed_on_it() -> None:
    assert serve_token(LiveRequest("127.0.0.1", 0)) is None
    assert len(serve_token(LiveRequest("0.0.0.0", 0)) or "") >= 20
    assert serve_token(LiveRequest("0.0.0.0", 0, token="given-token")) == "given-token"
    with serving({"frame": 1}) as server:
        assert _get(server.port, "/state")[0] == 200
    assert parse_serve("9000") == ("127.0.0.1", 9000)
    with pytest.raises(ConfigError, match="--serve"):
        parse_serve("host:port")
    with pytest.raises(ConfigError, match="--token"):
        LiveRequest(token="short")
    with pytest.raises(ConfigError, match="--alert-webhook"):
        LiveRequest(webhook="ftp://x")


def test_a_port_in_use_is_a_clear_error() -> None:
    taken = bind("127.0.0.1", 0)
    try:
        with pytest.raises(ConfigError, match="cannot listen"):
            bind("127.0.0.1", taken.getsockname()[1])
    finally:
        taken.close()


def _events(port: int, count: int, timeout_s: float = 5.0) -> list[dict]:
    """The first ``count`` events of /events."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout_s)
    conn.request("GET", "/events")
    response = conn.getresponse()
    out = []
    while len(out) < count:
        line = response.fp.readline()
        if line.startswith(b"data: "):
            out.append(json.loads(line[6:]))
    conn.close()
    return out


def test_a_viewer_gets_the_current_state_first_and_a_slow_one_never_blocks_publishing() -> None:
    with serving({"frame": 7}) as server:
        first, = _events(server.port, 1)
        assert first == {"frame": 7, "full": True}
        # a viewer that connects and reads nothing more
        slow = http.client.HTTPConnection("127.0.0.1", server.port, timeout=5)
        slow.request("GET", "/events")
        slow.getresponse()
        deadline = time.monotonic() + 5
        while server.viewers() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert server.viewers() == 1
        big = json.dumps({"pad": "x" * 200_000})
        t0 = time.perf_counter()
        for _ in range(300):  # 60 MB to a viewer that reads none of it
            server.publish(big)
        assert time.perf_counter() - t0 < 0.5
        time.sleep(0.5)
        viewer = next(iter(server._viewers))
        assert viewer.dropped > 200  # it missed updates instead of holding them all
        slow.close()


def _geo() -> LiveGeo:
    """A nadir camera 30 m up over the origin for 100 frames at 10 fps, and a 10 x 10 m zone around it."""
    f = 100
    poses = FramePoses.from_arrays(Intrinsics.from_hfov(320, 180, 69.0), 52.0, 17.0, np.zeros(f), np.zeros(f),
                                   np.full(f, 30.0), np.zeros(f), np.full(f, -90.0), np.zeros(f), fps=10.0)
    zone = LiveZone("square", np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]]))
    ring = lon_lat(zone.polygon_m, 52.0, 17.0).tolist()
    return LiveGeo(poses, 1.7, lon_lat(footprints(poses), 52.0, 17.0), (zone,), (ring,), (), *poses.lat_lon())


def _points(frame: int, n: int) -> TrackedPoints:
    """``n`` people near the image centre (so inside the zone)."""
    xy = np.column_stack([150.0 + np.arange(n) * 3, np.full(n, 90.0)])
    return TrackedPoints(frame, np.arange(1, n + 1), xy, np.ones(n), np.zeros(n, bool))


def test_a_dense_zone_raises_an_alert_in_alerts_jsonl_and_at_the_webhook_and_clears(tmp_path: Path) -> None:
    hook = Webhook()
    logged: list[str] = []
    rule = AlertRule("zone", "square", "density_per_m2", 0.05, for_s=0.5)  # 5 people in 100 m²
    monitor = LiveMonitor(tmp_path, LiveRequest(webhook=hook.url), 10.0, geo=_geo(), rules=(rule,), log=logged.append)
    rgb = np.zeros((180, 320, 3), np.uint8)
    try:
        for k in range(1, 21):
            monitor.on_frame(k, _points(k, 6 if k <= 10 else 3), [], rgb)
        state = monitor.state()
    finally:
        monitor.close()
        hook.close()
    events = [json.loads(line) for line in (tmp_path / "alerts.jsonl").read_text().splitlines()]
    assert [(e["state"], e["frame"]) for e in events] == [("raised", 6), ("cleared", 11)]  # 0.5 s at 10 fps
    raised = events[0]
    assert raised["zone"] == "square" and raised["value"] == pytest.approx(0.06) and raised["threshold"] == 0.05
    assert raised["position"]["lat"] == pytest.approx(52.0, abs=1e-6) and raised["video_time_s"] == 0.5
    assert [e["state"] for e in hook.got] == ["raised", "cleared"] and hook.got[0]["zone"] == "square"
    assert state["frame"] == 20 and state["in_view"] == 3 and state["unique"] == 6 and state["alerts"] == []
    person = state["people"][0]
    assert person["lat"] == pytest.approx(52.0, abs=2e-5) and state["zones"][0]["occupancy"] == 3
    assert logged == []


def test_a_dead_webhook_is_reported_once_and_the_run_goes_on(tmp_path: Path) -> None:
    logged: list[str] = []
    dead = bind("127.0.0.1", 0)
    url = f"http://127.0.0.1:{dead.getsockname()[1]}/"
    dead.close()  # nothing listens there now
    rule = AlertRule("zone", "square", "occupancy", 2, for_s=0.0)
    monitor = LiveMonitor(tmp_path, LiveRequest(webhook=url), 10.0, geo=_geo(), rules=(rule,), log=logged.append)
    rgb = np.zeros((180, 320, 3), np.uint8)
    for k in range(1, 9):
        monitor.on_frame(k, _points(k, 3 if k % 2 else 0), [], rgb)  # raised and cleared four times
    monitor.close()
    assert len((tmp_path / "alerts.jsonl").read_text().splitlines()) == 8
    assert len(logged) == 1 and "--alert-webhook" in logged[0]


def test_a_silent_live_source_and_missing_telemetry_are_alerts(tmp_path: Path) -> None:
    monitor = LiveMonitor(tmp_path, LiveRequest(stall_s=0.4), 10.0, live_source=True, geo=_geo())
    rgb = np.zeros((180, 320, 3), np.uint8)
    try:
        monitor.on_frame(1, _points(1, 2), [], rgb)
        time.sleep(1.0)
        assert monitor.state()["source"] == "stalled" and monitor.state()["alerts"][0]["kind"] == "source"
        monitor.on_frame(2, _points(2, 2), [], rgb)
        assert monitor.state()["source"] == "ok"
        monitor.on_frame(101, _points(101, 2), [], rgb)  # beyond the 100 frames of telemetry
        state = monitor.state()
        assert [a["kind"] for a in state["alerts"]] == ["telemetry"] and "lat" not in state["people"][0]
        monitor.on_frame(50, _points(50, 2), [], rgb)
    finally:
        monitor.close()
    events = [json.loads(line) for line in (tmp_path / "alerts.jsonl").read_text().splitlines()]
    assert [(e["kind"], e["state"]) for e in events] == [("source", "raised"), ("source", "cleared"),
                                                        ("telemetry", "raised"), ("telemetry", "cleared")]


def test_the_page_carries_its_token_and_inlines_everything() -> None:
    page = render_live_page("crowd <live>", "abc-token-123")
    assert "crowd &lt;live&gt;" in page and '"abc-token-123"' in page
    assert "src=" not in page.split("<script>")[0] and "http://" not in page.replace("http://www.w3.org", "")


def test_without_a_map_the_state_has_image_positions_only(tmp_path: Path) -> None:
    monitor = LiveMonitor(tmp_path, LiveRequest(), 25.0)
    try:
        monitor.on_frame(1, _points(1, 3), [], np.zeros((180, 320, 3), np.uint8))
        state = monitor.state(with_history=True)
    finally:
        monitor.close()
    assert state["in_view"] == 3 and state["zones"] == [] and state["drone"] is None
    assert [set(p) for p in state["people"]] == [{"id", "x", "y", "coasting"}] * 3
    assert state["history"] == [[1, 3]] and state["image"]["frame"] == 1 and state["size"] == [320, 180]
    assert (tmp_path / "alerts.jsonl").read_text() == ""
