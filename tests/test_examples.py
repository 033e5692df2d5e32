"""Every script in examples/ runs as it is and prints what its docstring promises."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: What each example must print (a regular expression over its output).
EXPECTED = {
    "track_video_counts_per_minute.py": r"\d+ people counted in 75 frames.*\nminute 1: \d+ new people, [\d.]+ in view",
    "custom_detector.py": r"frame 60: \d+ detections, \d+ people shown\n(\d+) people tracked",
    "evaluate_predictions.py": r"2 sequences: HOTA 0\.\d+, T-mAP [\d.]+, ID switches \d+, Tr-nMAE [\d.]+",
    "counting_line_geojson.py": r"\d+ people tracked; \d+ points in .*tracks\.geojson\nline middle: \d+ in, \d+ out",
    "live_stream.py": r"stream ended: \d+ people counted, \d+ frames dropped",
}


def test_every_example_is_tested() -> None:
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_the_example_runs(name: str, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, str(EXAMPLES / name)], capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert re.search(EXPECTED[name], done.stdout), done.stdout
    if name == "custom_detector.py":
        assert int(re.search(EXPECTED[name], done.stdout).group(1)) > 10  # the blobs are followed into tracks
