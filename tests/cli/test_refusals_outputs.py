"""A user's file is never overwritten or deleted by mistake: outputs that are inputs (or inside them),
files a run would replace without --overwrite, and the options whose values would write files no
reader takes back; each refused in one line with exit code 2, before anything is written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.cli.bad_inputs import World, refused
from tests.cli.test_bad_inputs import run_in_process

MINE = "mine, not crowdtrack's\n"





def mine(path: Path) -> Path:
    """A user's own file at ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(MINE, encoding="utf-8")
    return path


def copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


# ---- 1, 2: --json that is an input, or someone's other file --------------------------------------------------


def test_eval_json_inside_pred_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    pred = copy(world.pred, tmp_path / "pred")
    before = (pred / "tiny.txt").read_bytes()
    out = run_in_process(["eval", "--gt", str(world.gt), "--pred", str(pred), "--json", str(pred / "tiny.txt")], capfd)
    refused(out, "tiny.txt", "--pred", "--json")
    assert (pred / "tiny.txt").read_bytes() == before


def test_eval_loc_json_equal_to_seqmap_is_refused(world: World, tmp_path: Path,
                                                  capfd: pytest.CaptureFixture[str]) -> None:
    seqmap = tmp_path / "seqmap.txt"
    seqmap.write_text("name\ntiny\ntiny2\n", encoding="utf-8")
    out = run_in_process(["eval-loc", "--gt", str(world.gt), "--dets", str(world.pred), "--seqmap", str(seqmap),
                          "--json", str(seqmap)], capfd)
    refused(out, "--seqmap", "--json")
    assert seqmap.read_text(encoding="utf-8") == "name\ntiny\ntiny2\n"


def test_eval_json_over_a_file_that_is_not_json_is_refused(world: World, tmp_path: Path,
                                                           capfd: pytest.CaptureFixture[str]) -> None:
    other = mine(tmp_path / "notes.txt")
    out = run_in_process(["eval", "--gt", str(world.gt), "--pred", str(world.pred), "--json", str(other)], capfd)
    refused(out, "notes.txt", "not a JSON document", "--json")
    assert other.read_text(encoding="utf-8") == MINE


def test_eval_json_replaces_an_earlier_result(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    earlier = tmp_path / "r.json"
    earlier.write_text('{"earlier": true}\n', encoding="utf-8")
    out = run_in_process(["eval", "--gt", str(world.gt), "--pred", str(world.pred), "--json", str(earlier)], capfd)
    assert out.code == 0, out.stderr
    assert "combined" in json.loads(earlier.read_text(encoding="utf-8"))


def test_ablation_json_inside_data_is_refused(world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    data = copy(world.clip.parent, tmp_path / "sim")
    before = (data / "tiny" / "sim.yaml").read_bytes()
    out = run_in_process(["ablation", "--data", str(data), "--out", str(tmp_path / "ab"), "--json",
                          str(data / "tiny" / "sim.yaml")], capfd)
    refused(out, "sim.yaml", "--data", "--json")
    assert (data / "tiny" / "sim.yaml").read_bytes() == before
    assert not (tmp_path / "ab").exists()


# ---- 3: train classifier --out -------------------------------------------------------------------------------


def test_train_classifier_out_inside_data_is_refused(world: World, tmp_path: Path,
                                                     capfd: pytest.CaptureFixture[str]) -> None:
    data = copy(world.train, tmp_path / "train")
    target = data / "a" / "gt" / "gt.txt"
    before = target.read_bytes()
    out = run_in_process(["train", "classifier", "--data", str(data), "--out", str(target), "--epochs", "1",
                          "--batch", "4", "--every", "4"], capfd)
    refused(out, "gt.txt", "--data", "--out")
    assert target.read_bytes() == before


def test_train_classifier_out_over_another_file_needs_overwrite(world: World, tmp_path: Path,
                                                                capfd: pytest.CaptureFixture[str]) -> None:
    other = mine(tmp_path / "weights.bin")
    argv = ["train", "classifier", "--data", str(world.train), "--out", str(other), "--epochs", "1", "--batch", "4",
            "--every", "4"]
    refused(run_in_process(argv, capfd), "weights.bin", "--overwrite")
    assert other.read_text(encoding="utf-8") == MINE
    done = run_in_process([*argv, "--overwrite"], capfd)
    assert done.code == 0, done.stderr
    again = run_in_process(argv, capfd)  # a classifier crowdtrack wrote is replaced without asking
    assert again.code == 0, again.stderr


# ---- 4: perturb, detsim and localise do not replace files in --out -------------------------------------------


@pytest.mark.parametrize("command", ["perturb", "detsim"])
def test_derived_files_do_not_replace_a_users_file(command: str, world: World, tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    users = mine(tmp_path / "d1" / "tiny.txt")
    argv = [command, "--gt", str(world.gt), "--out", str(tmp_path / "d1")]
    refused(run_in_process(argv, capfd), "d1", "tiny.txt", "--overwrite")
    assert users.read_text(encoding="utf-8") == MINE and not (tmp_path / "d1" / "tiny2.txt").exists()
    done = run_in_process([*argv, "--overwrite"], capfd)
    assert done.code == 0, done.stderr
    assert users.read_text(encoding="utf-8") != MINE and (tmp_path / "d1" / "tiny2.txt").is_file()


@pytest.mark.parametrize("where", [".", "tiny", "new/sub"])
def test_derived_files_never_go_into_the_ground_truth(where: str, world: World, tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    gt = copy(world.gt, tmp_path / "gt")
    listing = sorted(p.relative_to(gt) for p in gt.rglob("*"))
    refused(run_in_process(["detsim", "--gt", str(gt), "--out", str(gt / where), "--overwrite"], capfd), "--gt",
            "--out")
    assert sorted(p.relative_to(gt) for p in gt.rglob("*")) == listing


def test_localise_does_not_replace_a_users_file(world: World, tmp_path: Path,
                                                capfd: pytest.CaptureFixture[str]) -> None:
    users = mine(tmp_path / "l1" / "tiny.txt")
    refused(run_in_process(["localise", str(world.video), "--out", str(tmp_path / "l1")], capfd), "l1", "tiny.txt",
            "--overwrite")
    assert users.read_text(encoding="utf-8") == MINE


# ---- 5: track-dets does not track into its own input ---------------------------------------------------------


@pytest.mark.parametrize("mode", ["--overwrite", "--resume"])
def test_track_dets_refuses_its_detections_as_out(mode: str, world: World, tmp_path: Path,
                                                  capfd: pytest.CaptureFixture[str]) -> None:
    run1 = tmp_path / "run1"
    first = run_in_process(["track-dets", "--dets", str(world.pred), "--gt", str(world.gt), "--out", str(run1)], capfd)
    assert first.code == 0, first.stderr
    before = {p.name: p.read_bytes() for p in run1.iterdir()}
    refused(run_in_process(["track-dets", "--dets", str(run1), "--gt", str(world.gt), "--out", str(run1), mode],
                           capfd), "run1", "--dets", "--out")
    assert {p.name: p.read_bytes() for p in run1.iterdir()} == before


def test_track_dets_refuses_an_out_that_holds_the_detections(world: World, tmp_path: Path,
                                                             capfd: pytest.CaptureFixture[str]) -> None:
    dets = copy(world.pred, tmp_path / "run" / "dets")
    (tmp_path / "run" / "summary.json").write_text("{}", encoding="utf-8")  # a run: --overwrite would empty it
    refused(run_in_process(["track-dets", "--dets", str(dets), "--gt", str(world.gt), "--out", str(tmp_path / "run"),
                            "--overwrite"], capfd), "holds --dets")
    assert sorted(p.name for p in dets.iterdir()) == ["tiny.txt", "tiny2.txt"]


# ---- 6, 7: options that make no sense together ---------------------------------------------------------------


def test_brief_frames_without_explain_is_refused(world: World, capfd: pytest.CaptureFixture[str]) -> None:
    argv = ["eval", "--gt", str(world.gt), "--pred", str(world.pred), "--brief-frames", "7"]
    refused(run_in_process(argv, capfd), "--brief-frames", "--explain")
    ok = run_in_process([*argv, "--explain"], capfd)
    assert ok.code == 0, ok.stderr


def test_validating_on_the_training_folder_is_refused(world: World, tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tl"
    same = ["train", "localiser", "--data", str(world.train), "--val", str(world.train / "." / "a" / ".."), "--out",
            str(out), "--epochs", "1", "--steps", "1"]
    refused(run_in_process(same, capfd), "--data")
    linked = tmp_path / "val"
    linked.mkdir()
    (linked / "a").symlink_to(world.train / "a")
    shared = ["train", "localiser", "--data", str(world.train), "--val", str(linked), "--out", str(out), "--epochs",
              "1", "--steps", "1"]
    refused(run_in_process(shared, capfd), "shares the sequence", "--data")
    assert not out.exists()


# ---- 8, 9, 10: values that would write what no reader takes back ---------------------------------------------


@pytest.mark.parametrize("name", ["a\nb", "a b", ".hidden", "-dash", "x" * 101, "a;b"])
def test_sim_refuses_an_unsafe_sequence_name(name: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    refused(run_in_process(["sim", "--out", str(tmp_path / "s18"), "--frames", "2", "--name", name], capfd), "--name")
    assert not (tmp_path / "s18").exists()


def test_perturb_refuses_a_jitter_that_writes_unreadable_coordinates(world: World, tmp_path: Path,
                                                                      capfd: pytest.CaptureFixture[str]) -> None:
    refused(run_in_process(["perturb", "--gt", str(world.gt), "--out", str(tmp_path / "p19"), "--jitter-px", "1e6"],
                           capfd), "--jitter-px")
    assert not (tmp_path / "p19").exists()


def test_track_dets_refuses_a_frame_size_its_detections_lie_far_outside(world: World, tmp_path: Path,
                                                                        capfd: pytest.CaptureFixture[str]) -> None:
    """--frame-size overrides seqinfo.ini (whose size may be wrong), but not with one the detections contradict."""
    argv = ["track-dets", "--dets", str(world.pred), "--out", str(tmp_path / "t23"), "--frame-size", "10x10"]
    refused(run_in_process([*argv, "--gt", str(world.gt)], capfd), "tiny.txt", "outside the 10x10 image")
    refused(run_in_process(argv, capfd), "tiny.txt", "outside the 10x10 image", "--frame-size")
    assert not (tmp_path / "t23").exists()
    ok = run_in_process([*argv[:-1], "320x180", "--gt", str(world.gt)], capfd)
    assert ok.code == 0, ok.stderr


# ---- demo: its tracks folder -----------------------------------------------------------------------------------


def test_demo_keeps_a_users_files_where_its_tracks_go(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    theirs = mine(tmp_path / "x" / "tracks" / "tracks.txt")  # tracks.txt alone looked like an earlier run
    out = run_in_process(["demo", "--out", str(tmp_path / "x"), "--frames", "2"], capfd)
    refused(out, "tracks", "summary.json")
    assert theirs.read_text(encoding="utf-8") == MINE
    assert not (tmp_path / "x" / "demo").exists()

