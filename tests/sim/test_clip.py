"""End to end: ``crowdtrack sim`` on the tiny preset, its files, exact ground truth, determinism."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pymap3d
import pytest
import yaml

from crowdtrack.errors import InputError
from crowdtrack.geo.camera import HEAD_HEIGHT_M, Intrinsics, Pose, project
from crowdtrack.io.mot import read_mot
from crowdtrack.io.sequences import read_seqinfo
from crowdtrack.io.video import read_frames
from crowdtrack.sim.clip import ground_truth, plan, simulate_clip
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config, base = load_preset("tiny")
    return simulate_clip(config, 7, tmp_path_factory.mktemp("sim"), base)


def test_the_files_of_a_sequence(tiny: Path) -> None:
    info = read_seqinfo(tiny / "seqinfo.ini")
    assert (info.length, info.width, info.height) == (60, 320, 180)
    gt = read_mot(tiny / "gt" / "gt.txt", num_frames=60)
    assert len(np.unique(gt.frame)) == 60
    assert ((gt.xy >= 0) & (gt.xy < [320, 180])).all()  # only people inside the image are listed
    telemetry = np.loadtxt(tiny / "telemetry.csv", delimiter=",", skiprows=1)
    assert telemetry.shape == (60, 7)
    assert len(list(read_frames(tiny / "tiny.mp4"))) == 60
    assert json.loads((tiny / "camera.json").read_text())["width"] == 320
    assert yaml.safe_load((tiny / "sim.yaml").read_text())["preset"] == "tiny"  # what ablation groups by


def test_ground_truth_is_exact(tiny: Path) -> None:
    """Ground positions, through the logged telemetry and camera, land on the image truth to 1e-6 px."""
    cam = json.loads((tiny / "camera.json").read_text())
    intr = Intrinsics(cam["width"], cam["height"], cam["fx"], cam["fy"], cam["cx"], cam["cy"])
    telemetry = np.loadtxt(tiny / "telemetry.csv", delimiter=",", skiprows=1)
    ground = np.loadtxt(tiny / "ground.csv", delimiter=",", skiprows=1)
    gt = np.loadtxt(tiny / "gt" / "gt.txt", delimiter=",")
    np.testing.assert_array_equal(ground[:, :2], gt[:, :2])  # the same rows, in the same order
    origin = cam["origin"]
    worst = 0.0
    for frame, _, lat, lon, alt, heading, pitch in telemetry[::7]:
        e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, origin["lat"], origin["lon"], 0.0)
        pose = Pose(float(e), float(n), alt, heading, pitch)
        rows = ground[:, 0] == frame
        uv, _ = project(intr, pose, np.column_stack([ground[rows, 2:4], np.full(rows.sum(), HEAD_HEIGHT_M)]))
        worst = max(worst, float(np.abs(uv - (gt[rows, 2:4] + 10.0)).max()))
    assert worst < 1e-6


def test_the_clutter_is_listed_where_it_is_in_the_image(tiny: Path) -> None:
    """``gt/clutter.txt``: the scene's clutter centres projected into every frame, inside the image only."""
    config, base = load_preset("tiny")
    flight, _, scene = plan(config, 7, base)
    listed = read_mot(tiny / "gt" / "clutter.txt")
    assert len(listed) and ((listed.xy >= 0) & (listed.xy < [320, 180])).all()
    frame = int(listed.frame[0])
    uv, _ = project(config.camera.intrinsics, flight.at(frame - 1),
                    np.column_stack([scene.clutter_xy, np.zeros(len(scene.clutter_xy))]))
    here = listed.frame == frame
    assert np.allclose(listed.xy[here], uv[listed.id[here] - 1], atol=1e-9)


def test_ground_truth_without_rendering_is_the_clip_s(tiny: Path) -> None:
    config, base = load_preset("tiny")
    table, flight = ground_truth(config, 7, base)
    written = read_mot(tiny / "gt" / "gt.txt")
    np.testing.assert_array_equal(table.id, written.id)
    np.testing.assert_allclose(table.xy, written.xy, atol=1e-9)
    np.testing.assert_array_equal(table.conf, written.conf)
    assert len(flight) == 60


def test_same_seed_same_clip(tiny: Path, tmp_path: Path) -> None:
    config, base = load_preset("tiny")
    again = simulate_clip(config, 7, tmp_path, base)
    for name in ("gt/gt.txt", "ground.csv", "telemetry.csv", "sim.yaml"):
        assert (again / name).read_bytes() == (tiny / name).read_bytes()
    # x264 is not always bit-exact between runs (two variants, 41 dB apart, in ten runs): within codec noise
    for a, b in zip(read_frames(tiny / "tiny.mp4"), read_frames(again / "tiny.mp4"), strict=True):
        assert np.abs(a.astype(float) - b).mean() < 3.0
    other = simulate_clip(replace(config, name="other"), 8, tmp_path, base)
    assert (other / "gt" / "gt.txt").read_bytes() != (tiny / "gt" / "gt.txt").read_bytes()


def test_rendered_frames_are_byte_identical_before_encoding() -> None:
    config, base = load_preset("tiny")
    frames = []
    for _ in range(2):
        flight, crowd, scene = plan(config, 3, base)
        renderer = Renderer(scene, config.camera.intrinsics, config.look, config.imaging, seed=3)
        looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(3))
        here = crowd.present[5]
        ids = crowd.ids[5][here]
        look = Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids])
        image = renderer.render(flight.at(5), crowd.xy[5][here], crowd.heading[5][here], crowd.moving[5][here],
                                look, 5, flight.at(4))[0]
        frames.append(image)
    assert frames[0].tobytes() == frames[1].tobytes()
    assert frames[0].std() > 5  # a textured scene, not a blank frame


def test_people_under_canopies_are_not_visible(tmp_path: Path) -> None:
    config, base = load_preset("tiny")
    shady = replace(config, frames=10, scene=replace(config.scene, occluder_fraction=0.4))
    gt = np.loadtxt(simulate_clip(shady, 1, tmp_path, base) / "gt" / "gt.txt", delimiter=",")
    hidden = gt[:, 6] == 0
    assert 0 < hidden.sum() < len(gt)
    np.testing.assert_array_equal(gt[hidden, 8], 0.0)


def test_bad_preset_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("frames: 10\ncrowd: {peple: 3}\n")
    with pytest.raises(InputError, match="unknown setting 'crowd.peple'"):
        load_preset(str(bad))
    with pytest.raises(Exception, match="unknown preset"):
        load_preset("nonexistent")


def test_cli_writes_a_training_set(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from crowdtrack.cli.app import app

    result = CliRunner().invoke(app, ["sim", "--out", str(tmp_path), "--preset", "tiny", "--frames", "5", "--images"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "tiny" / "img1").iterdir()) == [f"{i:06d}.jpg" for i in range(1, 6)]
    again = CliRunner().invoke(app, ["sim", "--out", str(tmp_path), "--preset", "tiny"])
    assert again.exit_code == 2 and "exists and is not empty" in again.output
    bad = CliRunner().invoke(app, ["sim", "--out", str(tmp_path), "--preset", "nope"])
    assert bad.exit_code == 2 and "unknown preset" in bad.output


def test_real_trajectories_replayed_on_the_ground(tmp_path: Path) -> None:
    """DroneCrowd 070 (hovering drone, 100 m) laid on the ground and seen again from 100 m at nadir:
    with the same field of view the image truth comes back where it was annotated."""
    sample = Path(__file__).parents[2] / "crowdtrack" / "data" / "sample" / "dronecrowd-070" / "gt" / "gt.txt"
    preset = tmp_path / "replay.yaml"
    preset.write_text(
        "name: replay\nframes: 20\ncamera: {width: 1920, height: 1080, hfov_deg: 69.0}\n"
        "flight: {altitude_m: 100.0, vibration_deg: 0.0, vibration_m: 0.0}\n"
        f"trajectories: {{path: {sample}, altitude_m: 100.0, image_width: 1920, image_height: 1080, hfov_deg: 69.0}}\n"
        "scene: {occluder_fraction: 0.0}\n")
    config, base = load_preset(str(preset))
    table, _ = ground_truth(config, 0, base)
    original = read_mot(sample)
    first = original.frame <= 20
    head_shift = np.abs(table.xy - [960.0, 540.0]) * 1.7 / 100.0  # heads are 1.7 m nearer: r_head = r H / (H - h)
    assert len(table.frame) == int(first.sum())
    order = np.lexsort((table.id, table.frame))
    expect = np.lexsort((original.id[first], original.frame[first]))
    np.testing.assert_allclose(np.abs(table.xy[order] - original.xy[first][expect]), head_shift[order], atol=1e-6)
