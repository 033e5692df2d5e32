"""Inputs of ``crowdtrack track`` and ``crowdtrack batch`` that were skipped or found too late: a given
--camera that is missing or broken (without --telemetry), a --resume of a finished run of another
source, a batch source's camera, telemetry or ground truth that the workers or the metrics would
refuse, and YAML files that repeat a key; each refused in one line with exit code 2, before anything
is written."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.config import parse_yaml
from crowdtrack.errors import InputError
from tests.cli import bad_inputs as b
from tests.cli.bad_inputs import World, refused
from tests.cli.test_bad_inputs import run_in_process


def black_video(path: Path, frames: int = 1) -> Path:
    """A small black MP4 (another source than the shared clip)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (64, 48))
    for _ in range(frames):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()
    return path


# ---- 1: a given --camera that is missing or broken, without --telemetry ---------------------------------------


def test_track_camera_that_does_not_parse_is_refused_without_telemetry(
        world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    camera = Path(b.write(tmp_path / "badcam.json", '{"model": '))
    out = run_in_process(["track", str(world.video), "--out", str(tmp_path / "run"), "--camera", str(camera)], capfd)
    refused(out, "badcam.json", "not valid JSON")
    assert not (tmp_path / "run").exists()


def test_track_camera_that_does_not_exist_is_refused_without_telemetry(
        world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    out = run_in_process(["track", str(world.video), "--out", str(tmp_path / "run"), "--camera",
                          str(tmp_path / "nonexistent.json")], capfd)
    refused(out, "nonexistent.json", "not found")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("column", "name", "content"), [("camera", "badcam.json", '{"model": '),
                                                       ("telemetry", "tel.csv", "frame,alt_m\n1,abc\n")])
def test_batch_row_file_that_does_not_parse_is_refused_before_ray(
        column: str, name: str, content: str, world: World, tmp_path: Path,
        capfd: pytest.CaptureFixture[str]) -> None:
    b.write(tmp_path / name, content)
    manifest = b.write(tmp_path / "list.csv", f"source,{column}\n{world.video},{name}\n")
    out = run_in_process(["batch", manifest, "--out", str(tmp_path / "runs"), "--workers", "1"], capfd)
    refused(out, "list.csv", "source tiny", name)
    assert not (tmp_path / "runs").exists()


# ---- 2: --resume of a finished run checks its source and options ----------------------------------------------


@pytest.fixture(scope="module")
def finished(world: World, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run of the shared clip."""
    out = tmp_path_factory.mktemp("finished") / "run"
    result = CliRunner().invoke(app, ["track", str(world.video), "--out", str(out), "--no-report"])
    assert result.exit_code == 0, result.output
    return out


def test_resume_of_a_finished_run_of_another_source_is_refused(
        finished: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    before = (finished / "summary.json").read_bytes()
    other = black_video(tmp_path / "one.mp4")
    out = run_in_process(["track", str(other), "--out", str(finished), "--resume"], capfd)
    refused(out, "--resume", "--out", "tiny.mp4", "one.mp4")
    assert (finished / "summary.json").read_bytes() == before


def test_resume_of_a_finished_run_with_other_options_is_refused(
        world: World, finished: Path, capfd: pytest.CaptureFixture[str]) -> None:
    before = (finished / "summary.json").read_bytes()
    out = run_in_process(["track", str(world.video), "--out", str(finished), "--resume", "--no-cmc"], capfd)
    refused(out, "other settings (cmc)")
    assert (finished / "summary.json").read_bytes() == before


def test_resume_of_a_finished_run_of_its_own_source_has_nothing_to_do(
        world: World, finished: Path, capfd: pytest.CaptureFixture[str]) -> None:
    out = run_in_process(["track", str(world.video), "--out", str(finished), "--resume"], capfd)
    assert out.code == 0 and "nothing to resume" in out.stdout + out.stderr, out
    assert json.loads((finished / "summary.json").read_text())["source"] == "tiny"


# ---- 3: a batch source's ground truth, read up front as the metrics read it -------------------------------------


def gt_manifest(t: Path, video: Path, gt: Path) -> str:
    return b.write(t / "gt.yaml", f"sources:\n  - {{source: {video}, gt: {gt}}}\n")


def test_batch_gt_folder_without_seqinfo_is_refused_before_ray(
        world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    manifest = gt_manifest(tmp_path, world.video, world.clip / "gt")  # the gt/ inside the clip, not the clip
    out = run_in_process(["batch", manifest, "--out", str(tmp_path / "runs"), "--workers", "1"], capfd)
    refused(out, "gt.yaml", "source tiny", "seqinfo.ini", str(world.clip))
    assert not (tmp_path / "runs").exists()


def test_batch_gt_folder_with_a_broken_seqinfo_is_refused_before_ray(
        world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    seq = tmp_path / "seq"
    b.write(seq / "seqinfo.ini", "[Sequence]\nname=seq\n")
    b.write(seq / "gt" / "gt.txt", world.gt_txt.read_text())
    out = run_in_process(["batch", gt_manifest(tmp_path, world.video, seq), "--out", str(tmp_path / "runs"),
                          "--workers", "1"], capfd)
    refused(out, "gt.yaml", "seqinfo.ini", "seqLength")
    assert not (tmp_path / "runs").exists()


def test_batch_gt_that_is_a_file_is_refused_before_ray(world: World, tmp_path: Path,
                                                        capfd: pytest.CaptureFixture[str]) -> None:
    out = run_in_process(["batch", gt_manifest(tmp_path, world.video, world.gt_txt), "--out",
                          str(tmp_path / "runs"), "--workers", "1"], capfd)
    refused(out, "gt.yaml", "gt.txt", "not a folder")
    assert not (tmp_path / "runs").exists()


# ---- 4: YAML with a repeated key ----------------------------------------------------------------------------------


def test_sim_preset_with_a_repeated_key_is_refused(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    preset = b.write(tmp_path / "dup.yaml", "frames: 4\nframes: 6\n")
    out = run_in_process(["sim", "--preset", preset, "--out", str(tmp_path / "ysim"), "--name", "dup"], capfd)
    refused(out, "dup.yaml:2:", "'frames'", "repeated", "line 1")
    assert not (tmp_path / "ysim").exists()


def test_batch_manifest_with_a_repeated_key_in_a_row_is_refused(
        world: World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    manifest = b.write(tmp_path / "list.yaml", f"sources:\n  - source: {world.video}\n    lag: 0\n    lag: 2\n")
    out = run_in_process(["batch", manifest, "--out", str(tmp_path / "runs"), "--workers", "1"], capfd)
    refused(out, "list.yaml:4:", "'lag'", "repeated")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("text", ["a: {x: 1, x: 2}\n", "a:\n  - b: 1\n    b: 2\n", "1: a\n1.0: b\n"],
                         ids=["flow", "nested", "equal-numbers"])
def test_parse_yaml_refuses_every_repeated_key(text: str) -> None:
    with pytest.raises(InputError, match="repeated"):
        parse_yaml(text, "f.yaml")


def test_parse_yaml_keeps_distinct_keys_and_repeats_across_mappings() -> None:
    assert parse_yaml("a: {x: 1}\nb: {x: 2}\nc: [{x: 1}, {x: 2}]\n", "f.yaml") == {
        "a": {"x": 1}, "b": {"x": 2}, "c": [{"x": 1}, {"x": 2}]}
