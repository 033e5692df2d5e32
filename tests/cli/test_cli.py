from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from crowdtrack.cli.app import app

runner = CliRunner()


def test_sample_perturb_eval_round_trip(tmp_path: Path) -> None:
    gt, pred, out = tmp_path / "gt", tmp_path / "pred", tmp_path / "r.json"
    assert runner.invoke(app, ["sample", str(gt)]).exit_code == 0
    assert runner.invoke(app, ["perturb", "--gt", str(gt), "--out", str(pred), "--seed", "0"]).exit_code == 0
    res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--json", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    assert doc["protocol"] == "paper"
    assert set(doc["sequences"]) == {"dronecrowd-070", "upcount-0035"}
    for key in ("HOTA", "T-mAP", "T-AP@10", "T-AP@15", "T-AP@20", "IDSW", "Tr-MAE", "Tr-MAE-std", "Tr-nMAE",
                "Tr-nMAE-std", "MOTA", "IDF1", "GT_IDs", "IDs", "PointHOTA"):
        assert key in doc["combined"]
    assert isinstance(doc["combined"]["IDSW"], int) and 0 < doc["combined"]["HOTA"] < 1
    # Same seed, same predictions: the evaluation is reproducible.
    runner.invoke(app, ["perturb", "--gt", str(gt), "--out", str(tmp_path / "p2"), "--seed", "0"])
    assert (pred / "dronecrowd-070.txt").read_text() == (tmp_path / "p2" / "dronecrowd-070.txt").read_text()


def test_eval_loc_on_ground_truth_is_perfect(tmp_path: Path) -> None:
    gt = tmp_path / "gt"
    runner.invoke(app, ["sample", str(gt)])
    dets = tmp_path / "dets"
    dets.mkdir()
    for seq in gt.iterdir():
        if seq.is_dir():
            (dets / f"{seq.name}.txt").write_text((seq / "gt" / "gt.txt").read_text())
    res = runner.invoke(app, ["eval-loc", "--gt", str(gt), "--dets", str(dets)])
    assert res.exit_code == 0, res.output
    assert "L-mAP 100.00" in res.output


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    gt = tmp_path / "gt"
    runner.invoke(app, ["sample", str(gt)])
    pred = tmp_path / "pred"
    pred.mkdir()
    (pred / "dronecrowd-070.txt").write_text("1,1,0,0,20,20,1\n1,1,5,5,20,20,1\n")
    (pred / "upcount-0035.txt").write_text("")
    res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred)])
    assert res.exit_code == 2
    assert "dronecrowd-070.txt:2: id 1 appears twice in frame 1" in res.output
    res = runner.invoke(app, ["eval", "--gt", str(tmp_path / "missing"), "--pred", str(pred)])
    assert res.exit_code == 2 and "ground-truth folder not found" in res.output


def test_parallel_jobs_give_the_same_results_and_errors(tmp_path: Path) -> None:
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    runner.invoke(app, ["sample", str(gt)])
    runner.invoke(app, ["perturb", "--gt", str(gt), "--out", str(pred), "--seed", "1"])
    docs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"r{jobs}.json"
        res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--json", str(out), "--jobs", jobs])
        assert res.exit_code == 0, res.output
        docs.append(json.loads(out.read_text()))
    assert docs[0] == docs[1]
    (pred / "upcount-0035.txt").write_text("1,1,0,0,20,20,1\n0,1,5,5,20,20,1\n")  # fails inside a worker
    res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(pred), "--jobs", "2"])
    assert res.exit_code == 2 and "upcount-0035.txt:2: frame < 1" in res.output


def test_detsim_track_eval_pipeline(tmp_path: Path) -> None:
    gt, dets, tracks = tmp_path / "gt", tmp_path / "dets", tmp_path / "tracks"
    runner.invoke(app, ["sample", str(gt)])
    assert runner.invoke(app, ["detsim", "--gt", str(gt), "--out", str(dets), "--seed", "1"]).exit_code == 0
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--gt", str(gt),
                              "--altitude", "60", "--preset", "paper-alt", "--frame-size", "1920x1080"])
    assert res.exit_code == 0, res.output
    lines = (tracks / "dronecrowd-070.txt").read_text().splitlines()
    assert lines and all(line.split(",")[4:6] == ["20.0", "20.0"] for line in lines)
    res = runner.invoke(app, ["eval", "--gt", str(gt), "--pred", str(tracks)])
    assert res.exit_code == 0, res.output


def test_track_dets_refuses_bad_altitude_before_writing(tmp_path: Path) -> None:
    gt, dets, tracks = tmp_path / "gt", tmp_path / "dets", tmp_path / "tracks"
    runner.invoke(app, ["sample", str(gt)])
    runner.invoke(app, ["detsim", "--gt", str(gt), "--out", str(dets)])
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--altitude", "dronecrowd"])
    assert res.exit_code == 2 and "not a DroneCrowd test sequence" in res.output
    assert not tracks.exists()
    alt = tmp_path / "alt"
    alt.mkdir()
    (alt / "dronecrowd-070.txt").write_text("50\n" * 3)
    (alt / "upcount-0035.txt").write_text("50\n")
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--altitude", str(alt),
                              "--gt", str(gt)])
    assert res.exit_code == 2 and "altitudes for" in res.output
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--altitude", "-5"])
    assert res.exit_code == 2 and "positive number of metres" in res.output
    res = runner.invoke(app, ["track-dets", "--dets", str(tmp_path / "none"), "--out", str(tracks)])
    assert res.exit_code == 2 and "holds no detection file" in res.output
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--frame-size", "1920"])
    assert res.exit_code == 2 and "WIDTHxHEIGHT" in res.output


def test_track_dets_set_changes_one_setting(tmp_path: Path) -> None:
    gt, dets = tmp_path / "gt", tmp_path / "dets"
    runner.invoke(app, ["sample", str(gt)])
    runner.invoke(app, ["detsim", "--gt", str(gt), "--out", str(dets)])
    rows = {}
    for label, extra in (("preset", []), ("no coasting", ["--set", "output.coasting=0"])):
        out = tmp_path / label
        res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(out), "--gt", str(gt), *extra])
        assert res.exit_code == 0, res.output
        rows[label] = len((out / "upcount-0035.txt").read_text().splitlines())
    assert 0 < rows["no coasting"] < rows["preset"]  # coasting tracks are no longer written
    states = {line.split(",")[8] for line in (tmp_path / "preset" / "upcount-0035.txt").read_text().splitlines()}
    assert states == {"0", "1"}  # the visibility column: 1 matched in the frame, 0 shown coasting
    states = {line.split(",")[8] for line in (tmp_path / "no coasting" / "upcount-0035.txt").read_text().splitlines()}
    assert states == {"1"}
    for bad, message in (("max_age", "expected NAME=VALUE"), ("gate.nope=3", "not a tracker setting"),
                         ("gate=3", "is a group of settings"),
                         ("max_age=30", "did you mean lifecycle.max_age"),
                         ("lifecycle.max_age=soon", "max_age: must be a whole number"),
                         ("lifecycle.drop_outside=1", "must be true or false"),
                         ("scores.low_score=high", "low_score: must be a number"),
                         ("lifecycle.max_age=-1", "max_age: must be a finite number >= 0")):
        res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tmp_path / "x"), "--set", bad])
        assert res.exit_code == 2 and message in res.output, (bad, res.output)
    assert not (tmp_path / "x").exists()
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tmp_path / "x"), "--method", "gog",
                              "--set", "lifecycle.max_age=3"])
    assert res.exit_code == 2 and "not of gog" in res.output


def test_track_dets_with_gog(tmp_path: Path) -> None:
    gt, dets, tracks = tmp_path / "gt", tmp_path / "dets", tmp_path / "tracks"
    runner.invoke(app, ["sample", str(gt)])
    runner.invoke(app, ["detsim", "--gt", str(gt), "--out", str(dets)])
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--method", "gog"])
    assert res.exit_code == 0, res.output
    assert (tracks / "upcount-0035.txt").read_text().strip()
    res = runner.invoke(app, ["track-dets", "--dets", str(dets), "--out", str(tracks), "--method", "magic"])
    assert res.exit_code == 2 and "unknown method" in res.output
