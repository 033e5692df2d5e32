"""``crowdtrack annotate`` on the command line: served until Ctrl+C, or a page written with --no-serve."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.io.training_data import read_labelled_frames
from crowdtrack.viz.annotate_page import DATA_ID, TOKEN_HEADER


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("clip")
    result = CliRunner().invoke(app, ["sim", "--preset", "tiny", "--frames", "6", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out / "tiny" / "tiny.mp4"


def test_served_until_ctrl_c_and_a_save_is_reported(clip: Path, tmp_path: Path) -> None:
    out = tmp_path / "data"
    proc = subprocess.Popen([sys.executable, "-c", "from crowdtrack.cli.app import main; main()", "annotate",
                             str(clip), "--out", str(out), "--frames", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        for line in proc.stdout:  # type: ignore[union-attr]
            lines.append(line)
            if line.startswith("annotate at "):
                break
        match = re.match(r"annotate at (http://127\.0\.0\.1:\d+/) ", lines[-1])
        assert match, lines
        url = match.group(1)
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        data = json.loads(re.search(rf'id="{DATA_ID}">(.*?)</script>', page, re.S).group(1))  # type: ignore[union-attr]
        request = urllib.request.Request(url + "save", method="POST", data=b'{"frames": [[[5, 6]], [[7.5, 8]]]}',
                                         headers={TOKEN_HEADER: data["token"], "Content-Type": "application/json"})
        assert json.loads(urllib.request.urlopen(request, timeout=10).read())["points"] == 2
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert f"saved 2 heads in 2 frames to {out / 'tiny'}" in rest and rest.rstrip().endswith("stopped")
    assert "Traceback" not in err
    labelled = read_labelled_frames(out)
    np.testing.assert_allclose(np.vstack(labelled.points), [[5, 6], [7.5, 8]], atol=1e-9)


def test_no_serve_writes_the_page_and_says_where_gt_goes(clip: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["annotate", str(clip), "--out", str(tmp_path / "data"), "--frames", "3",
                                      "--no-serve"])
    assert result.exit_code == 0, result.output
    page = tmp_path / "data" / "tiny" / "annotate.html"
    assert f"wrote {page}" in result.output and str(tmp_path / "data" / "tiny" / "gt" / "gt.txt") in result.output
    assert page.is_file() and len(list((tmp_path / "data" / "tiny" / "img1").glob("*.jpg"))) == 3


def test_a_bad_option_is_one_line(clip: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["annotate", str(clip), "--out", str(tmp_path / "data"), "--frames", "7"])
    assert result.exit_code == 2
    assert result.stderr.strip() == f"crowdtrack: error: --frames: must be at most the 6 frames {clip} has, got 7"
