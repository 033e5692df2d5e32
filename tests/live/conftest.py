"""What the live end-to-end tests share: a short simulated clip with its ground truth, a lines/zones
file around its crowd, a local webhook, and ``crowdtrack track --serve`` in a process of its own."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.geo.georef import metres_per_degree
from tests.helpers.udp import udp_port_taken
from tests.helpers.webhook import Webhook

ROOT = Path(__file__).resolve().parents[2]
#: Frames of the test clip: enough for tracks to be confirmed and an alert to hold, under a minute.
FRAMES = 40


@pytest.fixture(scope="session")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny preset (320 x 180, 40 people, a drone flying and turning at 30 m), 40 frames."""
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    config, base = load_preset("tiny")
    return simulate_clip(replace(config, frames=FRAMES), 3, tmp_path_factory.mktemp("live-clip"), base)


def ground_truth(clip: Path) -> dict[int, np.ndarray]:
    """Every frame's true people as (N, 2) [lat, lon]."""
    rows: dict[int, list] = {}
    with open(clip / "ground.csv") as fh:
        for r in csv.DictReader(fh):
            rows.setdefault(int(r["frame"]), []).append((float(r["lat"]), float(r["lon"])))
    return {f: np.array(v) for f, v in rows.items()}


def distances_m(latlon: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest true person, m."""
    east, north = metres_per_degree(float(truth[:, 0].mean()))
    d = (latlon[:, None, :] - truth[None, :, :]) * np.array([north, east])
    return np.sqrt((d ** 2).sum(-1)).min(axis=1)


#: The live points are the tracker's (the localiser's, Kalman-filtered), not the truth: at 30 m a pixel
#: of this 320 px wide clip is 13 cm on the ground, and a tracker shows the odd false track (the
#: simulator's clutter), so most markers, not every one, must be near a true person.
MEDIAN_ERROR_M = 0.6
NEAR_M = 1.5


def assert_near_truth(error_m: np.ndarray, median_m: float = MEDIAN_ERROR_M) -> None:
    """The markers' distances to the nearest true person: a median under ``median_m`` (0.6 m, about 5 px
    here), and most (over half) within 1.5 m. Not every one: the page draws the tracker's view of the
    newest frame, coasting predictions and the odd false track included, and which frame a page is
    checked at varies from run to run (2 to 3 of a frame's 8 to 10 markers were beyond 1.5 m in
    runs with the current localiser weights). A map placed wrongly moves them all: the median
    catches that."""
    far = int(np.sum(error_m >= NEAR_M))
    assert len(error_m) and np.median(error_m) < median_m and far < len(error_m) / 2, \
        error_m.round(2).tolist()


def lines_file(clip: Path, folder: Path, density: float = 0.0004) -> Path:
    """A zone around the whole crowd with a low density threshold (raised as soon as people are
    tracked), and a line through its middle."""
    truth = np.concatenate(list(ground_truth(clip).values()))
    lat, lon = np.median(truth, axis=0)
    (s, w), (n, e) = truth.min(axis=0) - 0.0002, truth.max(axis=0) + 0.0002
    path = folder / "lines.yaml"
    path.write_text(f"lines:\n  - name: middle\n    points: [[{lat - 0.0002}, {lon}], [{lat + 0.0002}, {lon}]]\n"
                    f"    alert: {{flow_per_min: 1000, for_s: 5}}\n"
                    f"zones:\n  - name: plaza\n    points: [[{s}, {w}], [{s}, {e}], [{n}, {e}], [{n}, {w}]]\n"
                    f"    alert: {{density_per_m2: {density}, for_s: 0.2}}\n")
    return path


@pytest.fixture
def webhook() -> Iterator[Webhook]:
    hook = Webhook()
    yield hook
    hook.close()


class Tracking:
    """``crowdtrack track ... --serve`` running in a child process; :attr:`url` is its page's address."""

    def __init__(self, args: list[str], timeout_s: float = 90.0, env: dict[str, str] | None = None,
                 command: str = "track") -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "400", **(env or {})}
        self.proc = subprocess.Popen([sys.executable, "-c", "from crowdtrack.cli.app import app; app()", command,
                                      *args], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.output: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        deadline = time.monotonic() + timeout_s
        self.url = None
        while self.url is None:
            found = [m for line in list(self.output) if (m := re.search(r"live: (http://\S+)", line))]
            if found:
                self.url = found[0].group(1)
            elif self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise AssertionError("the live server did not start:\n" + "".join(self.output))
            else:
                time.sleep(0.1)

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.output.append(line)

    @property
    def port(self) -> int:
        return int(re.search(r":(\d+)/", self.url).group(1))  # type: ignore[union-attr]

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            return self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait(5)


class StreamSender:
    """Sends a clip's frames as MPEG-TS (H.264, no B-frames, a key frame every 5) over UDP to 127.0.0.1, as a drone's
    ground station relays its feed: ``period_s`` apart, with a silence of ``gap_s`` after frame
    ``gap_after``. It waits for the receiver to listen, and after ``hold_after`` frames for
    :attr:`go` (the test's signal that the server is up)."""

    def __init__(self, video: Path, port: int, *, period_s: float = 0.5, gap_after: int = 0, gap_s: float = 0.0,
                 hold_after: int = 3) -> None:
        import av

        with av.open(str(video)) as container:
            self.frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        self.port, self.period_s, self.hold_after = port, period_s, hold_after
        self.gap_after, self.gap_s = gap_after, gap_s
        self.go = threading.Event()
        self.sent = 0
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self._send()
        except BaseException as err:  # noqa: BLE001 (reported by the test)
            self.error = err

    def _send(self) -> None:
        import av

        deadline = time.monotonic() + 60
        while not udp_port_taken(self.port) and time.monotonic() < deadline:
            time.sleep(0.05)
        h, w = self.frames[0].shape[:2]
        with av.open(f"udp://127.0.0.1:{self.port}?pkt_size=1316", mode="w", format="mpegts") as out:
            stream = out.add_stream("libx264", rate=25, options={"tune": "zerolatency", "preset": "ultrafast",
                                                                 "crf": "12", "g": "5"})
            stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
            for k, rgb in enumerate(self.frames):
                if k == self.hold_after:
                    self.go.wait(90)
                frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                frame.pts = k
                for packet in stream.encode(frame):
                    out.mux(packet)
                self.sent = k + 1
                time.sleep(self.gap_s if self.gap_after and k + 1 == self.gap_after else self.period_s)
            for packet in stream.encode(None):
                out.mux(packet)
