"""Every tracker preset keeps giving exactly the tracks it gave before the configuration was regrouped.

The digests were taken with the flat ``TrackerConfig`` of version 0.1.0 (``crowdtrack sample``'s real
ground truth, ``crowdtrack detsim --seed 3``, then ``crowdtrack track-dets`` with each preset and
``--altitude 80``, strictly online: ``--lag 0``; and GOG); a change that moves any preset's output by one
bit fails here.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app

DIGESTS = {
    ("paper", "dronecrowd-070"): "4ddea0d08f824c372a1f53ff4b618b6f",
    ("paper", "upcount-0035"): "f005d3e0bf0c17509d0b2c344ef863ab",
    ("paper-alt", "dronecrowd-070"): "ec389275f1cc7326d2b0379facbd2193",
    ("paper-alt", "upcount-0035"): "11402fc8a5f32de45ec7a0022cc33671",
    ("reference", "dronecrowd-070"): "c9c5539697bec3c5f8d346239b1bb4c9",
    ("reference", "upcount-0035"): "52b1653fde7d02ee3aee64a7fec11ba2",
    ("crowdtrack", "dronecrowd-070"): "23605871c276e9ef28f2f1c106c12a4d",
    ("crowdtrack", "upcount-0035"): "42330c3d78d4edb80ee8bb4194645612",
    ("gog", "dronecrowd-070"): "1892fc7e40508e88be21ee49f09f694a",
    ("gog", "upcount-0035"): "1d8e7a18a1f65d1e1bddb6cd277f22ae",
}


@pytest.fixture(scope="module")
def detections(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("presets")
    runner = CliRunner()
    assert runner.invoke(app, ["sample", str(root / "gt")]).exit_code == 0
    result = runner.invoke(app, ["detsim", "--gt", str(root / "gt"), "--out", str(root / "dets"), "--seed", "3"])
    assert result.exit_code == 0, result.output
    return root / "gt", root / "dets"


@pytest.mark.parametrize("preset", ["paper", "paper-alt", "reference", "crowdtrack", "gog"])
def test_each_presets_tracks_are_byte_equal_to_before(preset: str, detections: tuple[Path, Path],
                                                       tmp_path: Path) -> None:
    gt, dets = detections
    args = ["track-dets", "--dets", str(dets), "--out", str(tmp_path), "--gt", str(gt)]
    args += ["--method", "gog"] if preset == "gog" else ["--preset", preset, "--altitude", "80", "--lag", "0"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    for name in ("dronecrowd-070", "upcount-0035"):
        digest = hashlib.md5((tmp_path / f"{name}.txt").read_bytes()).hexdigest()
        assert digest == DIGESTS[preset, name], f"{preset} on {name}"
