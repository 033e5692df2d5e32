"""Checkpoints of the online parts: a restored tracker (with its correlation filters) and camera motion
estimator go on exactly as the originals do, and a checkpoint file can hold numbers only, never code."""

from __future__ import annotations

import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.errors import InputError
from crowdtrack.io.checkpoint import MANIFEST, read_checkpoint, write_checkpoint
from crowdtrack.track.cmc import CameraMotionEstimator, CmcConfig
from crowdtrack.track.config import preset, with_overrides
from crowdtrack.track.lag import LaggedOutput
from crowdtrack.track.snapshot import SnapshotError, capture, restore
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, TrackedPoints


def _frames(n: int, rng: np.random.Generator) -> list[FrameContext]:
    """People walking in a 200 x 120 image, some missed, with random feature maps (for the filters)."""
    start = rng.uniform([20, 20], [180, 100], size=(12, 2))
    step = rng.normal(0, 1.0, size=(12, 2))
    frames = []
    for f in range(1, n + 1):
        xy = start + f * step
        seen = rng.random(12) > 0.25
        features = rng.normal(size=(16, 60, 100)).astype(np.float32)
        frames.append(FrameContext.of(f, xy[seen] + rng.normal(0, 0.3, (int(seen.sum()), 2)),
                                      rng.uniform(0.4, 1.0, int(seen.sum())), features=features,
                                      frame_size=(200, 120), altitude_m=40.0))
    return frames


def _same(a: TrackedPoints, b: TrackedPoints) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("id", "xy", "score", "coasting")) \
        and a.frame == b.frame


@pytest.mark.parametrize("at", [1, 7, 19])
def test_a_restored_tracker_goes_on_exactly_like_the_original(tmp_path: Path, at: int) -> None:
    config = with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3}).with_modules(ddcf=True, cls=False)
    frames = _frames(30, np.random.default_rng(at))
    original = Tracker(config)
    for ctx in frames[:at]:
        original.step(ctx)
    manifest, arrays = capture(original)
    write_checkpoint(tmp_path / "c.npz", {"tracker": manifest}, arrays)
    state, loaded = read_checkpoint(tmp_path / "c.npz")
    resumed = Tracker(config)
    restore(resumed, state["tracker"], loaded)
    shown = 0
    for ctx in frames[at:]:
        a, b = original.step(ctx), resumed.step(ctx)
        assert _same(a, b), ctx.index
        shown += len(a)
    assert shown > 0 and original.next_id == resumed.next_id > 1


@pytest.mark.parametrize("at", [2, 9, 21])
def test_a_restored_lagged_output_settles_the_same_frames(tmp_path: Path, at: int) -> None:
    """The frames waiting in the lag go into the checkpoint too: a resumed run writes what the
    uninterrupted one writes, frame for frame."""
    config = with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3, "output.coasting": 4})
    frames = _frames(30, np.random.default_rng(at))
    original = LaggedOutput(Tracker(config), lag=6)
    for ctx in frames[:at]:
        original.step(ctx)
    manifest, arrays = capture(original.tracker)
    write_checkpoint(tmp_path / "c.npz", {"tracker": manifest},
                     {**arrays, **{f"lag:{k}": v for k, v in original.state().items()}})
    state, loaded = read_checkpoint(tmp_path / "c.npz")
    resumed = LaggedOutput(Tracker(config), lag=6)
    restore(resumed.tracker, state["tracker"], {k: v for k, v in loaded.items() if not k.startswith("lag:")})
    resumed.load_state({k[4:]: v for k, v in loaded.items() if k.startswith("lag:")})
    written = 0
    for ctx in frames[at:]:
        a, b = original.step(ctx)[1], resumed.step(ctx)[1]
        assert len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True)), ctx.index
        written += sum(len(x) for x in a)
    rest_a, rest_b = original.flush(), resumed.flush()
    assert len(rest_a) == len(rest_b) == 6 and all(_same(x, y) for x, y in zip(rest_a, rest_b, strict=True))
    assert written > 0


def test_a_restored_camera_motion_estimator_gives_the_same_warps() -> None:
    rng = np.random.default_rng(5)
    ground = cv2.GaussianBlur(rng.integers(0, 255, (300, 400), dtype=np.uint8), (0, 0), 2)
    images = [cv2.warpAffine(ground, np.array([[1.0, 0.0, 2.0 * f], [0.0, 1.0, -f]]), (400, 300)) for f in range(6)]
    original = CameraMotionEstimator(CmcConfig(downscale=1))
    for image in images[:3]:
        original.update(image)
    resumed = CameraMotionEstimator(CmcConfig(downscale=1))
    restore(resumed, *capture(original))
    for image in images[3:]:
        a, b = original.update(image), resumed.update(image)
        assert a.ok and np.array_equal(a.warp, b.warp)


def test_a_snapshot_refuses_state_it_cannot_keep_and_objects_of_another_shape() -> None:
    class Holder:
        def __init__(self) -> None:
            self.n = 1
            self.lookup = {"a": 1}  # dicts are not captured: state added later must not be lost silently

    with pytest.raises(SnapshotError, match="lookup"):
        capture(Holder())

    class Small:
        def __init__(self) -> None:
            self.n = 1

    class Large(Small):
        def __init__(self) -> None:
            super().__init__()
            self.m = np.zeros(2)

    with pytest.raises(SnapshotError, match="lacks"):
        restore(Large(), *capture(Small()))


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (exec, (f"open({str(self.marker)!r}, 'w')",))


def test_a_checkpoint_holding_a_pickle_is_refused_unread(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    path = tmp_path / "checkpoint.npz"
    payload = np.empty(1, dtype=object)
    payload[0] = _Payload(marker)
    np.savez(path, **{MANIFEST: np.frombuffer(b"{}", np.uint8)}, evil=payload)  # numpy pickles object arrays
    assert pickle.dumps(payload[0])  # the file does hold a pickle that would run exec
    with pytest.raises(InputError, match="checkpoint.npz: not a readable checkpoint"):
        read_checkpoint(path)
    assert not marker.exists()


def test_track_resume_from_a_crafted_checkpoint_runs_no_code_and_says_so_in_one_line(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"finished": false}\n')
    payload = np.empty(1, dtype=object)
    payload[0] = _Payload(marker)
    np.savez(out / "checkpoint.npz", **{MANIFEST: np.frombuffer(b'{"version": 1}', np.uint8)}, evil=payload)
    video = tmp_path / "v.mp4"
    from crowdtrack.io.video import VideoWriter

    with VideoWriter(video, 64, 48, 25.0) as writer:
        for _ in range(3):
            writer.write(np.zeros((48, 64, 3), np.uint8))
    result = CliRunner().invoke(app, ["track", str(video), "--out", str(out), "--resume"])
    assert result.exit_code == 2 and not marker.exists()
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "checkpoint.npz" in lines[0] and "Traceback" not in result.output


def test_train_resume_from_a_crafted_file_runs_no_code_and_says_so_in_one_line(tmp_path: Path) -> None:
    import torch

    marker = tmp_path / "ran"
    torch.save({"model": {}, "architecture": "dot-lite", "payload": _Payload(marker)}, tmp_path / "last.pt")
    result = CliRunner().invoke(app, ["train", "localiser", "--data", str(tmp_path / "none"), "--out",
                                      str(tmp_path / "out"), "--resume", str(tmp_path / "last.pt")])
    assert result.exit_code == 2 and not marker.exists()
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "last.pt" in lines[0], result.output
