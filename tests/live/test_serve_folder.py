"""``crowdtrack serve DIR``: the live state of a run folder that another process writes.

The "other process" here is a thread writing a run folder as ``crowdtrack track`` does (tracks.txt
frame by frame, summary.json replaced whole) with the clip's true tracks, so every served position
must be the simulator's own, to the digit.
"""

from __future__ import annotations

import csv
import http.client
import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from tests.live.conftest import FRAMES, Tracking, lines_file  # noqa: E402


def _write_run(clip: Path, folder: Path, period_s: float) -> None:
    """Write ``folder`` as a tracking run would, one frame every ``period_s``."""
    rows: dict[int, list[str]] = {}
    for line in (clip / "gt" / "gt.txt").read_text().splitlines():
        f, i, x, y, w, h, conf = line.split(",")[:7]
        if float(conf) > 0:  # the people in view
            rows.setdefault(int(f), []).append(f"{f},{i},{x},{y},{w},{h},1.0,-1,1,-1\n")
    ids: set[str] = set()
    with open(folder / "tracks.txt", "w") as fh:
        for frame in range(1, FRAMES + 1):
            fh.write("".join(rows.get(frame, [])))
            fh.flush()
            ids.update(r.split(",")[1] for r in rows.get(frame, []))
            summary = {"source": "tiny", "source_path": str(clip / "tiny.mp4"), "frames": frame, "source_fps": 25.0,
                       "frame_size": [320, 180], "finished": frame == FRAMES, "unique_count": len(ids)}
            (folder / "summary.json.tmp").write_text(json.dumps(summary))
            os.replace(folder / "summary.json.tmp", folder / "summary.json")
            time.sleep(period_s)


def _state(port: int) -> dict:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", "/state")
    doc = json.loads(conn.getresponse().read())
    conn.close()
    return doc


def test_serve_follows_a_run_folder_with_the_true_positions_and_alerts(clip: Path, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({  # as crowdtrack track writes it before its first frame
        "source": "tiny", "source_path": str(clip / "tiny.mp4"), "frames": 0, "source_fps": 25.0,
        "frame_size": [320, 180], "finished": False, "unique_count": 0}))
    serve = Tracking([str(folder), "--serve", "127.0.0.1:0", "--telemetry", str(clip / "telemetry.csv"),
                      "--lines", str(lines_file(clip, tmp_path)), "--linger", "5"], command="serve")
    with open(clip / "ground.csv") as fh:
        truth = {(int(r["frame"]), int(r["id"])): (float(r["lat"]), float(r["lon"])) for r in csv.DictReader(fh)}
    writer = threading.Thread(target=_write_run, args=(clip, folder, 0.1), daemon=True)
    try:
        assert _state(serve.port)["frame"] == 0  # served before the run's first frame
        writer.start()
        seen = set()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            state = _state(serve.port)
            if state["people"]:
                seen.add(state["frame"])
                got = np.array([[p["lat"], p["lon"]] for p in state["people"]])
                want = np.array([truth[(state["frame"], p["id"])] for p in state["people"]])
                np.testing.assert_allclose(got, want, atol=2e-7)  # the page's 7 decimals
                assert state["in_view"] == len(state["people"]) and state["drone"] is not None
            if state["finished"]:
                break
            time.sleep(0.15)
        assert state["finished"] and state["frame"] == FRAMES and len(seen) >= 5
        code = serve.proc.wait(30)  # it ends by itself, --linger after the run is finished
    finally:
        writer.join(10)
        serve.stop()
    alerts = [json.loads(line) for line in (folder / "alerts.jsonl").read_text().splitlines()]
    assert any(a.get("zone") == "plaza" and a["state"] == "raised" for a in alerts)
    assert code == 0, "".join(serve.output)
    assert "40 frames" in "".join(serve.output)
