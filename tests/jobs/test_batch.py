"""``crowdtrack batch`` on a local Ray cluster of two workers: four tiny clips, one with a corrupt video.

What must hold: the three good sources come out byte for byte as ``crowdtrack track`` writes each
alone, the corrupt one is recorded with its one-line error and the exit code is 1; a worker
killed in the middle of a task is restarted and its source tracked again, every good source
completing exactly once; ``--resume`` after a SIGKILL of the driver tracks only what was left.

One Ray cluster (two CPUs) serves the whole module; the SIGKILL test's first run is a subprocess
with a cluster of its own.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.io.batch_records import read_events
from tests.helpers.batch_clips import CORRUPT, GOOD, TRACK_OPTIONS, make_clips, track_alone

ray = pytest.importorskip("ray")

#: A step of the test that has not happened by then is a failure.
PATIENCE_S = 120


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_clips(tmp_path_factory.mktemp("clips"))


@pytest.fixture(scope="module")
def alone(clips: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    return track_alone(clips, tmp_path_factory.mktemp("alone"))


@pytest.fixture(scope="module")
def cluster() -> object:
    """A local Ray cluster of two CPUs: two worker actors of one core each."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=128 * 1024**2)
    yield ray
    ray.shutdown()


def _batch(*argv: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["batch", *argv])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.output


def _check_results(out: Path, alone: dict[str, bytes]) -> dict:
    """The good sources are complete and as ``crowdtrack track`` writes them; the corrupt one failed."""
    doc = json.loads((out / "batch.json").read_text())
    status = {r["name"]: r["status"] for r in doc["sources"]}
    assert status == {**dict.fromkeys(GOOD, "done"), CORRUPT: "failed"}
    for name in GOOD:
        assert (out / name / "tracks.txt").read_bytes() == alone[name], name
        assert json.loads((out / name / "summary.json").read_text())["finished"]
    failed = next(r for r in doc["sources"] if r["name"] == CORRUPT)
    assert "clip3.mp4" in failed["error"] and "\n" not in failed["error"]
    assert doc["done"] == 3 and doc["failed"] == 1 and doc["finished"]
    return doc


def test_a_batch_of_four_gives_three_sources_as_track_writes_them_and_one_failure(
        clips: Path, alone: dict[str, bytes], cluster: object, tmp_path: Path) -> None:
    out = tmp_path / "batch"
    code, output = _batch(str(clips), "--out", str(out), "--workers", "2", *TRACK_OPTIONS)
    assert code == 1, output
    assert f"crowdtrack: failed: {CORRUPT}: " in output
    assert "3 of 4 sources done, 1 failed" in output
    doc = _check_results(out, alone)
    # every source with ground truth is scored, and the scores pooled
    assert all("HOTA" in r["metrics"] for r in doc["sources"] if r["status"] == "done")
    assert doc["metrics"]["GT_IDs"] == sum(r["metrics"]["GT_IDs"] for r in doc["sources"] if r["status"] == "done")
    assert "| clip3 | failed |" in (out / "batch.md").read_text()
    assert Counter(e["name"] for e in read_events(out) if e["event"] == "done") == dict.fromkeys(GOOD, 1)


def test_a_worker_killed_mid_task_is_retried_and_every_good_source_completes_once(
        clips: Path, alone: dict[str, bytes], cluster: object, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    from crowdtrack.io.batch_manifest import SourceOptions
    from crowdtrack.jobs import batch

    monkeypatch.setattr(batch, "POLL_S", 0.02)
    out = tmp_path / "batch"
    killed: list[str] = []

    def kill_one(progress: batch.BatchProgress) -> None:
        """Kill the worker of the first source that has written a few frames."""
        if killed:
            return
        for name in progress.running:
            tracks = out / name / "tracks.txt"
            if name in GOOD and name in progress.pids and tracks.is_file() and tracks.stat().st_size > 0:
                os.kill(progress.pids[name], signal.SIGKILL)
                killed.append(name)
                return

    defaults = SourceOptions(overrides=("confirmation.min_hits=3",), lag_s=0.12, report=False)
    plan = batch.plan_batch(clips, out, defaults=defaults)
    result = batch.run_batch(plan, batch.Cluster(workers=2), kill_one)
    assert killed, "no worker was killed: the tasks ended before a frame was seen"
    _check_results(out, alone)
    assert [r["name"] for r in result.failed] == [CORRUPT]
    events = read_events(out)
    starts = Counter(e["name"] for e in events if e["event"] == "start")
    assert starts[killed[0]] == 2, events  # the killed attempt, and Ray's retry
    assert Counter(e["name"] for e in events if e["event"] == "done") == dict.fromkeys(GOOD, 1)


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _command(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the driver's processes in /proc")
def test_resume_after_a_sigkill_of_the_driver_tracks_only_what_was_left(
        clips: Path, alone: dict[str, bytes], cluster: object, tmp_path: Path) -> None:
    out = tmp_path / "batch"
    argv = ["batch", str(clips), "--out", str(out), "--workers", "1", *TRACK_OPTIONS]
    driver = subprocess.Popen([sys.executable, "-c", "from crowdtrack.cli.app import main; main()", *argv],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + PATIENCE_S
    while not any(e["event"] == "done" for e in read_events(out)):
        assert driver.poll() is None, driver.communicate()
        assert time.monotonic() < deadline, "the batch never finished a source"
        time.sleep(0.02)
    below = _descendants(driver.pid)
    driver.kill()
    driver.wait()
    # The driver's local cluster goes down with it (its workers and raylet within seconds); Ray's two agents
    # linger for a minute, writing nothing of the batch's: they are ended here.
    agents = {p for p in below if _command(p).startswith(("ray::DashboardAgent", "ray::RuntimeEnvAgent"))}
    while any(_alive(p) for p in below - agents):
        assert time.monotonic() < deadline, f"the killed batch's processes are still running: {below}"
        time.sleep(0.1)
    for pid in agents:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)
    before = read_events(out)
    finished = {e["name"] for e in before if e["event"] in ("done", "failed")}
    assert finished and finished < {*GOOD, CORRUPT}, "the kill came after every source had finished"

    code, output = _batch(str(clips), "--out", str(out), "--resume", *TRACK_OPTIONS)
    assert code == 1, output
    doc = _check_results(out, alone)
    after = read_events(out)[len(before):]
    done_before = {e["name"] for e in before if e["event"] == "done"}
    assert {e["name"] for e in after if e["event"] == "start"} == {*GOOD, CORRUPT} - done_before
    assert {r["name"] for r in doc["sources"] if not r["ran"]} == done_before
    assert Counter(e["name"] for e in read_events(out) if e["event"] == "done") == dict.fromkeys(GOOD, 1)


def test_a_bad_manifest_row_is_one_line_and_exit_code_2_before_any_work(clips: Path, tmp_path: Path) -> None:
    manifest = tmp_path / "list.csv"
    manifest.write_text(f"source,set\n{clips / 'clip0'},confirmation.min_hits=3\n{clips / 'clip1'},nonsense=1\n")
    out = tmp_path / "batch"
    code, output = _batch(str(manifest), "--out", str(out))
    assert code == 2 and output.count("\n") == 1 and "source clip1" in output, output
    assert not out.exists()


def _ray_cli() -> str | None:
    beside = Path(sys.executable).parent / "ray"
    return str(beside) if beside.is_file() else shutil.which("ray")


def _start_node(log: Path, *argv: str) -> subprocess.Popen[bytes]:
    """``ray start ... --block`` (SIGTERM takes its processes down), once it says it has started."""
    with log.open("wb") as fh:
        node = subprocess.Popen([_ray_cli(), "start", *argv, "--num-cpus", "1", "--node-ip-address", "127.0.0.1",
                                 "--object-store-memory", str(100 * 1024**2), "--block"], stdout=fh,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + PATIENCE_S
    while b"Ray runtime started" not in log.read_bytes():
        assert node.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.1)
    return node


def _stop(node: subprocess.Popen[bytes]) -> None:
    node.terminate()
    try:
        node.wait(timeout=60)
    except subprocess.TimeoutExpired:
        node.kill()
        node.wait()


@pytest.mark.skipif(_ray_cli() is None, reason="the ray command line is not installed")
def test_a_batch_on_a_hand_started_two_node_cluster_uses_both_nodes(
        clips: Path, alone: dict[str, bytes], tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    head = _start_node(tmp_path / "head.log", "--head", "--port", str(port), "--include-dashboard", "false",
                       "--disable-usage-stats")
    try:
        second = _start_node(tmp_path / "node.log", "--address", f"127.0.0.1:{port}")
        try:
            out = tmp_path / "batch"
            argv = ["batch", str(clips), "--out", str(out), "--address", f"127.0.0.1:{port}", "--workers", "2",
                    *TRACK_OPTIONS]
            run = subprocess.run([sys.executable, "-c", "from crowdtrack.cli.app import main; main()", *argv],
                                 capture_output=True, text=True, timeout=PATIENCE_S, stdin=subprocess.DEVNULL)
        finally:
            _stop(second)
    finally:
        _stop(head)
    assert run.returncode == 1, run.stderr
    doc = _check_results(out, alone)
    assert doc["workers"] == 2 and doc["threads_per_worker"] == 1
    # one worker per node (each has one CPU), and both took sources
    assert len({r["node"] for r in doc["sources"] if "node" in r}) == 2


def test_the_ablation_on_ray_gives_the_same_table_as_in_one_process(clips: Path, cluster: object,
                                                                    tmp_path: Path) -> None:
    """``crowdtrack ablation --address``: one task per sequence, the same numbers (but the speeds)."""
    from crowdtrack.jobs._ray import Cluster
    from crowdtrack.jobs.ablation import ablation

    data = tmp_path / "data"
    for name in GOOD[:2]:
        shutil.copytree(clips / name, data / name)
    here = ablation(data)
    there = ablation(data, cluster=Cluster(workers=2))

    def no_speeds(report: dict) -> dict:
        return {g: {row: {k: v for k, v in m.items() if k != "fps"} for row, m in t.items()}
                for g, t in report.items()}

    assert no_speeds(there) == no_speeds(here)
    assert sum(t["_localiser"]["sequences"] for t in there.values()) == 2


def test_the_evaluation_on_ray_gives_the_same_numbers_as_in_one_process(
        clips: Path, alone: dict[str, bytes], cluster: object, tmp_path: Path) -> None:
    """``crowdtrack eval --address``: one task per sequence."""
    from crowdtrack.jobs._ray import Cluster
    from crowdtrack.jobs.evaluate import evaluate

    for name, tracks in alone.items():
        (tmp_path / f"{name}.txt").write_bytes(tracks)
    here = evaluate(clips, tmp_path, allow_missing=True)
    there = evaluate(clips, tmp_path, allow_missing=True, cluster=Cluster())
    assert [s.name for s in there.sequences] == sorted([*GOOD, CORRUPT])
    assert there.summary() == here.summary()
