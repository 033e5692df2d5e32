"""Bad ``--serve`` options and inputs are refused in one line naming the option or file, exit code 2,
before any work (no output folder made)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")


def _refused(argv: list[str], names: str, out: Path | None = None) -> None:
    result = CliRunner().invoke(app, argv)
    text = result.output
    assert result.exit_code == 2, text
    assert "Traceback" not in text
    lines = [ln for ln in text.splitlines() if ln.startswith("crowdtrack: error: ")]
    assert len(lines) == 1 and names in lines[0], text
    if out is not None:
        assert not out.exists(), f"refused, but made {out}"


@pytest.fixture
def taken_port() -> int:
    from crowdtrack.viz.live_server import bind

    sock = bind("127.0.0.1", 0)
    yield sock.getsockname()[1]
    sock.close()


def test_bad_serve_options_are_refused_before_any_work(clip: Path, tmp_path: Path, taken_port: int) -> None:
    video, tel, out = str(clip / "tiny.mp4"), str(clip / "telemetry.csv"), tmp_path / "out"
    track = ["track", video, "--telemetry", tel, "--out", str(out)]
    _refused([*track, "--serve", "localhost:http"], "--serve", out)
    _refused([*track, "--serve", "70000"], "--serve", out)
    _refused([*track, "--serve", str(taken_port)], "--serve", out)  # in use
    _refused([*track, "--token", "abcdefgh1234"], "--token", out)  # without --serve
    _refused([*track, "--linger", "5"], "--linger", out)
    _refused([*track, "--serve", "0", "--token", "short"], "--token", out)
    _refused([*track, "--serve", "0", "--linger", "-1"], "--linger", out)
    _refused([*track, "--serve", "0", "--alert-webhook", "ftp://example/x"], "--alert-webhook", out)
    bad = tmp_path / "zones.yaml"
    bad.write_text("zones:\n  - name: z\n    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254]]\n"
                   "    alert: {density_per_m2: -1}\n")
    _refused([*track, "--serve", "0", "--lines", str(bad)], "zones.yaml", out)


def test_serve_refuses_a_missing_folder_and_a_bad_address(tmp_path: Path) -> None:
    _refused(["serve", str(tmp_path / "nope")], "nope")
    _refused(["serve", str(tmp_path), "--serve", "a b:1"], "--serve")
