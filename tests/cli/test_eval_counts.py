"""``crowdtrack eval``'s count tables and ``--explain``."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from crowdtrack.cli.app import app

runner = CliRunner()


def perturbed_sample(tmp_path: Path) -> tuple[Path, Path]:
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    assert runner.invoke(app, ["sample", str(gt)]).exit_code == 0
    assert runner.invoke(app, ["perturb", "--gt", str(gt), "--out", str(pred), "--seed", "0"]).exit_code == 0
    return gt, pred


def test_explain_adds_tables_after_the_unchanged_paper_table(tmp_path: Path) -> None:
    gt, pred = perturbed_sample(tmp_path)
    plain = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred)])
    out = tmp_path / "r.json"
    explained = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--explain", "--json", str(out)])
    assert plain.exit_code == 0 and explained.exit_code == 0, explained.output
    assert explained.output.startswith(plain.output)  # the paper's table first, then the count table, then more
    assert plain.output.index("HOTA") < plain.output.index("Count-MAE")
    assert "why the unique count is off" in explained.output and "why the unique count" not in plain.output
    doc = json.loads(out.read_text())
    for key in ("Count-MAE", "Count-nMAE", "Count-bias", "Count-MAE-seq", "Count-nMAE-seq", "Tr-bias", "Tr-nbias"):
        assert isinstance(doc["combined"][key], float), key
    pooled = doc["explain"]["pooled"]
    assert pooled["ids"] == doc["combined"]["IDs"] and pooled["gt_ids"] == doc["combined"]["GT_IDs"]
    assert pooled["ids"] == pooled["counted"] + pooled["fragments"] + pooled["duplicates"] + pooled["false_tracks"]
    assert pooled["gt_ids"] == pooled["counted"] + pooled["merged"] + pooled["brief"] + pooled["missed"]
    for name, seq in doc["sequences"].items():
        assert seq["Tr-error"] == seq["IDs"] - seq["GT_IDs"] == doc["explain"]["sequences"][name]["error"]
    assert doc["explain"]["settings"] == {"clear_threshold": 0.0, "duplicate_radius_px": 10.0, "brief_frames": 25}


def test_json_without_explain_has_no_breakdown(tmp_path: Path) -> None:
    gt, pred = perturbed_sample(tmp_path)
    out = tmp_path / "r.json"
    assert runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--json", str(out)]).exit_code == 0
    doc = json.loads(out.read_text())
    assert "explain" not in doc and "Count-MAE" in doc["combined"]


def test_bad_brief_frames_is_one_line_and_exit_2(tmp_path: Path) -> None:
    gt, pred = perturbed_sample(tmp_path)
    res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--explain", "--brief-frames", "0"])
    assert res.exit_code == 2 and "brief_frames: must be >= 1 frame, got 0" in res.output
