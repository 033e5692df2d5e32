"""Interrupted runs: Ctrl-C (SIGINT) and ``kill -9`` (SIGKILL) at random frames of ``crowdtrack track`` and
``crowdtrack track-dets``.

After each interruption every file in the run's folder is valid and agrees with the others, and
with what an uninterrupted run writes: ``summary.json`` and ``checkpoint.npz`` (or
``track-dets.json``) parse and name the same frame, every whole line of ``tracks.txt`` is the
uninterrupted run's (the file is a prefix of it), and no map or report of another run is there.
Then ``--resume`` completes the run to the same bytes as the uninterrupted one.

The runs are subprocesses (a signal to this process would stop pytest); the frame of each
interruption is drawn from a seeded generator, and the signal is sent once the run's output has
reached it. The frame the run actually stops at depends on timing, so what is checked holds for
any frame: that is the point of the test.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.io.checkpoint import read_checkpoint
from crowdtrack.io.mot import read_mot
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset

ENTRY = "from crowdtrack.cli.app import main; main()"
#: Frames of the clip: long enough for tracks to be confirmed and the run to span several checkpoints.
FRAMES = 16
#: A run that has not reached its frame, or not ended after its signal, by then is a failure.
PATIENCE_S = 120
#: The tracker, with tracks confirmed after a few frames so that the short clip has some.
#: A lag of 3 frames (the clip is 25 fps): the frames waiting in it must survive the interruption too.
TRACK_OPTIONS = ("--set", "confirmation.min_hits=3", "--no-report", "--lag", "0.12")
LAG = 3


def _cli(*argv: str) -> None:
    result = CliRunner().invoke(app, list(argv))
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config, base = load_preset("tiny")
    return simulate_clip(replace(config, frames=FRAMES), 3, tmp_path_factory.mktemp("clip"), base)


def _track_argv(clip: Path, out: Path, *extra: str) -> list[str]:
    return ["track", str(clip / "tiny.mp4"), "--out", str(out), "--telemetry", str(clip / "telemetry.csv"),
            *TRACK_OPTIONS, *extra]


@pytest.fixture(scope="module")
def reference(clip: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The uninterrupted run."""
    out = tmp_path_factory.mktemp("reference") / "out"
    _cli(*_track_argv(clip, out))
    assert read_mot(out / "tracks.txt").id.max() > 0, "the clip must have confirmed tracks"
    return out


def _start(argv: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", ENTRY, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True)


def _last_frame(path: Path) -> int:
    """The frame of the last whole line of a MOT file (0: none yet)."""
    if not path.is_file():
        return 0
    data = path.read_bytes()
    lines = data[:data.rfind(b"\n") + 1].splitlines()
    return int(lines[-1].split(b",")[0]) if lines else 0


def _interrupt(proc: subprocess.Popen[str], sig: signal.Signals, reached: callable) -> tuple[int, str]:
    """Send ``sig`` once ``reached()`` says so; returns the exit code and stderr."""
    deadline = time.monotonic() + PATIENCE_S
    while not reached():
        assert proc.poll() is None, f"the run ended before the frame: {proc.communicate()}"
        assert time.monotonic() < deadline, "the run never reached the frame"
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=PATIENCE_S)
    return proc.returncode, err


def _whole_lines(path: Path) -> bytes:
    data = path.read_bytes()
    return data[:data.rfind(b"\n") + 1]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_an_interrupted_track_run_is_consistent_and_resumes_to_the_same_tracks(
        sig: signal.Signals, clip: Path, reference: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(20 + int(sig))
    target = int(rng.integers(3, FRAMES - 3))
    out = tmp_path / "out"
    code, err = _interrupt(_start(_track_argv(clip, out)), sig, lambda: _last_frame(out / "tracks.txt") >= target)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if sig == signal.SIGINT:  # stopped at a frame boundary, checkpointed, said so on one line
        assert code == 130 and len(lines) == 1 and lines[0].startswith("crowdtrack: interrupted: "), err
    else:
        assert code == -signal.SIGKILL

    summary = json.loads((out / "summary.json").read_text())
    state, arrays = read_checkpoint(out / "checkpoint.npz")
    done = summary["frames"]
    assert not summary["finished"] and state["frame"] >= done and len(summary["count_per_frame"]) == done
    if sig == signal.SIGINT:
        assert summary["interrupted"] and state["frame"] == done + LAG and done >= target
        assert summary["frames_tracked"] == state["frame"]
    expected = (reference / "tracks.txt").read_bytes()
    written = _whole_lines(out / "tracks.txt")
    assert expected.startswith(written)  # every whole line is the uninterrupted run's
    assert len(written) >= state["tracks_bytes"] and arrays["counts"].tolist() == json.loads(
        (reference / "summary.json").read_text())["count_per_frame"][:done]
    ref_rows = read_mot(reference / "tracks.txt")
    assert state["tracks_bytes"] == len(b"".join(
        ln + b"\n" for ln in expected.splitlines() if int(ln.split(b",")[0]) <= done))
    assert summary["count_per_frame"] == np.bincount(ref_rows.frame, minlength=FRAMES + 1)[1:done + 1].tolist()
    assert not (out / "geo_summary.json").exists() and not (out / "tracks.geojson").exists()

    if sig == signal.SIGINT:  # a resumed run must be the same run; a fresh one would overwrite it
        result = CliRunner().invoke(app, _track_argv(clip, out, "--resume", "--no-cmc"))
        assert result.exit_code == 2 and "other settings (cmc)" in result.output, result.output
        result = CliRunner().invoke(app, _track_argv(clip, out))
        assert result.exit_code == 2 and "--overwrite" in result.output
    result = CliRunner().invoke(app, _track_argv(clip, out, "--resume"))
    assert result.exit_code == 0, result.output
    assert (out / "tracks.txt").read_bytes() == expected
    again = CliRunner().invoke(app, _track_argv(clip, out, "--resume"))
    assert again.exit_code == 0 and "nothing to resume" in again.output
    assert (out / "tracks.txt").read_bytes() == expected
    resumed, uninterrupted = (json.loads((d / "summary.json").read_text()) for d in (out, reference))
    assert resumed["finished"] and resumed["resumed_at"] == [state["frame"]]
    for key in ("frames", "unique_count", "count_per_frame", "cmc_failures"):
        assert resumed[key] == uninterrupted[key], key
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in reference.iterdir())  # nothing stray
    geo, geo_ref = (json.loads((d / "geo_summary.json").read_text()) for d in (out, reference))
    assert geo["unique_count"] == geo_ref["unique_count"] and geo["count_per_frame"] == geo_ref["count_per_frame"]
    assert (out / "tracks.geojson").read_bytes() == (reference / "tracks.geojson").read_bytes()


# ---- track-dets ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def detections(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The built-in sample's two sequences (300 and 461 frames) as simulated detections, and their ground
    truth (for the sequence lengths and image sizes)."""
    root = tmp_path_factory.mktemp("dets")
    _cli("sample", str(root / "gt"))
    _cli("detsim", "--gt", str(root / "gt"), "--out", str(root / "dets"), "--seed", "4")
    return root / "dets", root / "gt"


def _dets_argv(detections: tuple[Path, Path], out: Path, *extra: str) -> list[str]:
    dets, gt = detections
    return ["track-dets", "--dets", str(dets), "--out", str(out), "--gt", str(gt), *extra]


@pytest.fixture(scope="module")
def dets_reference(detections: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dets-reference") / "out"
    _cli(*_dets_argv(detections, out))
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_an_interrupted_track_dets_run_is_consistent_and_resumes_to_the_same_files(
        sig: signal.Signals, detections: tuple[Path, Path], dets_reference: Path, tmp_path: Path) -> None:
    names = sorted(p.stem for p in detections[0].glob("*.txt"))
    rng = np.random.default_rng(40 + int(sig))
    seq = names[int(rng.integers(len(names)))]
    target = int(rng.integers(20, 250))
    out = tmp_path / "out"
    partial = out / f"{seq}.txt.partial"
    code, err = _interrupt(_start(_dets_argv(detections, out)), sig,
                           lambda: (out / f"{seq}.txt").exists() or _last_frame(partial) >= target)
    if sig == signal.SIGINT:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 130 and lines == ["crowdtrack: interrupted"], err
    else:
        assert code == -signal.SIGKILL
    record = json.loads((out / "track-dets.json").read_text())
    assert not record["finished"] and set(record["sequences"]) == set(names)
    for name in names:  # a sequence's file is there whole, or not at all
        there = (out / f"{name}.txt").exists()
        assert there or name not in record["done"], name  # (killed between the rename and the record: there)
        if there:
            assert (out / f"{name}.txt").read_bytes() == (dets_reference / f"{name}.txt").read_bytes()
        if (out / f"{name}.txt.partial").exists():
            written = _whole_lines(out / f"{name}.txt.partial")
            assert (dets_reference / f"{name}.txt").read_bytes().startswith(written)

    result = CliRunner().invoke(app, _dets_argv(detections, out, "--resume"))
    assert result.exit_code == 0, result.output
    for name in names:
        assert (out / f"{name}.txt").read_bytes() == (dets_reference / f"{name}.txt").read_bytes()
    assert json.loads((out / "track-dets.json").read_text())["finished"]
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in dets_reference.iterdir())
    again = CliRunner().invoke(app, _dets_argv(detections, out))
    assert again.exit_code == 2 and "--overwrite" in again.output
