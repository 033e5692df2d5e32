"""Bad files refused with one line and exit code 2: frame folders with gaps or repeats, damaged run
folders under ``crowdtrack serve``, bad MOT values, prediction names that are no file, and a
seqinfo.ini its ground truth contradicts."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from crowdtrack.cli.app import app
from tests.cli import bad_inputs as b
from tests.cli.test_bad_inputs import run_in_process


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``sim/tiny`` (5 frames, with images) and ``pred/tiny.txt``, a copy of its ground truth."""
    from typer.testing import CliRunner

    root = tmp_path_factory.mktemp("refusals")
    result = CliRunner().invoke(app, ["sim", "--preset", "tiny", "--frames", "5", "--seed", "0", "--images",
                                      "--out", str(root / "sim")])
    assert result.exit_code == 0, result.output
    (root / "pred").mkdir()
    shutil.copy(root / "sim" / "tiny" / "gt" / "gt.txt", root / "pred" / "tiny.txt")
    return root


def refused(argv: list[str], capfd: pytest.CaptureFixture[str], names: str, absent: Path | None = None) -> str:
    """Run ``argv``; assert exit code 2 and one stderr line naming ``names``; return that line."""
    line = b.refused(run_in_process(argv, capfd), names)
    assert absent is None or not absent.exists()
    return line


def gt_copy(world: Path, tmp_path: Path) -> Path:
    """A copy of the ground-truth folder to edit."""
    shutil.copytree(world / "sim" / "tiny", tmp_path / "gt" / "tiny", ignore=shutil.ignore_patterns("img1", "*.mp4"))
    return tmp_path / "gt"


# ---- 1: frame folders ------------------------------------------------------------------------------------------------


def frames(world: Path, tmp_path: Path) -> Path:
    shutil.copytree(world / "sim" / "tiny" / "img1", tmp_path / "frames")
    return tmp_path / "frames"


def test_frame_folder_with_a_gap_is_refused(world: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    f = frames(world, tmp_path)
    (f / "000003.jpg").unlink()
    line = refused(["track", str(f), "--altitude", "30", "--out", str(tmp_path / "out")], capfd, "frames",
                   tmp_path / "out")
    assert "frame number 3 is missing" in line


def test_frame_folder_with_a_repeated_number_is_refused(world: Path, tmp_path: Path,
                                                       capfd: pytest.CaptureFixture[str]) -> None:
    f = frames(world, tmp_path)
    shutil.copy(f / "000002.jpg", f / "2.jpg")
    line = refused(["annotate", str(f), "--out", str(tmp_path / "out"), "--no-serve"], capfd, "frames",
                   tmp_path / "out")
    assert "frame number 2 appears twice" in line


def test_frame_folder_starting_late_is_refused(world: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    f = frames(world, tmp_path)
    (f / "000001.jpg").unlink()
    line = refused(["track", str(f), "--altitude", "30", "--out", str(tmp_path / "out")], capfd, "frames",
                   tmp_path / "out")
    assert "start at number 2" in line


def test_complete_frame_folders_are_read_in_order(world: Path, tmp_path: Path) -> None:
    from crowdtrack.io.source import open_source

    f = frames(world, tmp_path)
    for k in range(1, 6):  # numbered from 0, without zero padding: still every number once
        (f / f"{k:06d}.jpg").rename(f / f"img_{k - 1}.jpg")
    source = open_source(f)
    assert source.frame_count == 5 and [i for i, _ in source] == [1, 2, 3, 4, 5]


# ---- 2, 3: crowdtrack serve on a damaged run folder -----------------------------------------------------------------


def run_folder(tmp_path: Path, tracks: str = "1,7,0.0,10.0,20.0,20.0,0.9,-1,1,-1\n") -> Path:
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"source": "tiny", "frames": 1, "source_fps": 25.0,
                                                     "finished": True, "unique_count": 1}))
    (folder / "tracks.txt").write_text(tracks)
    return folder


@pytest.mark.parametrize("summary", ["{broken", "[]", '{"frames": "many"}'])
def test_serve_refuses_a_damaged_summary_at_once(tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                 summary: str) -> None:
    folder = run_folder(tmp_path)
    (folder / "summary.json").write_text(summary)
    refused(["serve", str(folder), "--serve", "127.0.0.1:0"], capfd, "summary.json")
    assert not (folder / "alerts.jsonl").exists()


@pytest.mark.parametrize("tracks", ["x,y\n", "1,7,0,0,20,20,abc,-1,1,-1\n", "1,7,0,0,-20,20,1,-1,1,-1\n"])
def test_serve_refuses_a_damaged_tracks_file(tmp_path: Path, capfd: pytest.CaptureFixture[str], tracks: str) -> None:
    folder = run_folder(tmp_path, tracks)
    line = refused(["serve", str(folder), "--serve", "127.0.0.1:0"], capfd, "tracks.txt:1")
    assert "tracks.txt" in line


# ---- 4: MOT values ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("column", "value", "said"), [(5, "-20", "w = -20"), (6, "-1", "h = -1"),
                                                       (8, "person", "column 8 (class)"),
                                                       (9, "abc", "column 9 (visibility)"),
                                                       (3, "1_000", "column 3"), (4, "\u0663\u0660", "column 4")])
def test_eval_refuses_bad_mot_values(world: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str], column: int,
                                     value: str, said: str) -> None:
    gt = gt_copy(world, tmp_path)
    lines = (gt / "tiny" / "gt" / "gt.txt").read_text().splitlines()
    fields = lines[4].split(",")
    fields[column - 1] = value
    lines[4] = ",".join(fields)
    (gt / "tiny" / "gt" / "gt.txt").write_text("\n".join(lines) + "\n")
    line = refused(["eval", "--gt", str(gt), "--pred", str(world / "pred")], capfd, "gt.txt:5")
    assert said in line


def test_track_dets_refuses_a_negative_width(world: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    dets = tmp_path / "dets"
    dets.mkdir()
    lines = (world / "pred" / "tiny.txt").read_text().splitlines()
    fields = lines[4].split(",")
    fields[4] = "-20"
    lines[4] = ",".join(fields)
    (dets / "tiny.txt").write_text("\n".join(lines) + "\n")
    refused(["track-dets", "--gt", str(world / "sim"), "--dets", str(dets), "--out", str(tmp_path / "out")], capfd,
            "tiny.txt:5", tmp_path / "out")


# ---- 5: --allow-missing and names that are no file -------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["dangling", "fifo", "device", "folder"])
def test_allow_missing_refuses_a_name_that_is_no_file(world: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                      kind: str) -> None:
    pred = tmp_path / "p"
    pred.mkdir()
    target = pred / "tiny.txt"
    if kind == "dangling":
        target.symlink_to(tmp_path / "nowhere")
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        target.symlink_to("/dev/zero")
    else:
        target.mkdir()
    refused(["eval", "--gt", str(world / "sim"), "--pred", str(pred), "--allow-missing"], capfd, "tiny.txt")


def test_allow_missing_still_scores_a_missing_file_as_empty(world: Path, tmp_path: Path,
                                                            capfd: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "p").mkdir()
    out = run_in_process(["eval", "--gt", str(world / "sim"), "--pred", str(tmp_path / "p"), "--allow-missing"], capfd)
    assert out.code == 0, out.stderr


# ---- 6: seqinfo.ini against its ground truth ------------------------------------------------------------------------


@pytest.mark.parametrize(("edits", "says"), [
    ((("imWidth=320", "imWidth=50"), ("imHeight=180", "imHeight=50")), "imWidth = 50"),  # an image too small
    ((("seqLength=5", "seqLength=3"),), "seqLength = 3"),  # ground truth beyond its length
], ids=["image-too-small", "beyond-seq-length"])
def test_eval_refuses_a_seqinfo_its_ground_truth_contradicts(edits: tuple[tuple[str, str], ...], says: str,
                                                             world: Path, tmp_path: Path,
                                                             capfd: pytest.CaptureFixture[str]) -> None:
    gt = gt_copy(world, tmp_path)
    ini = gt / "tiny" / "seqinfo.ini"
    text = ini.read_text()
    for old, new in edits:
        text = text.replace(old, new)
    ini.write_text(text)
    line = refused(["eval", "--gt", str(gt), "--pred", str(world / "pred")], capfd, "seqinfo.ini")
    assert says in line


def test_a_longer_seq_length_is_frames_with_nobody(world: Path, tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    gt = gt_copy(world, tmp_path)
    ini = gt / "tiny" / "seqinfo.ini"
    ini.write_text(ini.read_text().replace("seqLength=5", "seqLength=50"))
    out = run_in_process(["eval", "--gt", str(gt), "--pred", str(world / "pred")], capfd)
    assert out.code == 0, out.stderr


# ---- stream addresses ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("url", "says"), [("udp://127.0.0.1:99999", "port 99999 is not in 1 to 65535"),
                                           ("udp://127.0.0.1:0", "port 0"),
                                           ("rtsp://127.0.0.1:cam/live", "port 'cam' is not a number"),
                                           ("rtsp:///live", "no host")])
def test_a_stream_address_that_cannot_be_right_is_refused_at_once(url: str, says: str, tmp_path: Path,
                                                                   capfd: pytest.CaptureFixture[str]) -> None:
    # before, FFmpeg waited its whole timeout (about 10 s) on such an address, then failed
    line = refused(["track", url, "--altitude", "30", "--out", str(tmp_path / "out")], capfd, url, tmp_path / "out")
    assert says in line
