"""Bad weights and bad training or evaluation data refused with one line and exit code 2: checkpoints whose
tensors do not fit their layout, a ``model_config`` that is no layout, non-finite weights, a bare pickle
(its torch warning kept off the terminal), ground truth or training frames without people, and a
training image of another size than its sequence's."""

from __future__ import annotations

import copy
import os
import pickle
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from crowdtrack.io.weights import SHIPPED_CLASSIFIER, SHIPPED_LOCALISER
from tests.cli import bad_inputs as b
from tests.cli.test_bad_inputs import run_in_process


def refused(argv: list[str], capfd: pytest.CaptureFixture[str], names: str, absent: Path | None = None) -> str:
    """Run ``argv``; assert exit code 2, one stderr line naming ``names`` and nothing at ``absent``."""
    out = run_in_process(argv, capfd)
    line = b.refused(out, names)
    assert absent is None or not absent.exists()
    assert "training" not in out.stdout, out.stdout  # no progress bar before a refusal
    return line


def shipped() -> dict:
    return copy.deepcopy(torch.load(SHIPPED_LOCALISER, weights_only=True))


def saved(t: Path, name: str, state: object) -> str:
    torch.save(state, t / name)
    return str(t / name)


def resized(t: Path) -> str:
    state = shipped()
    state["model"][next(iter(state["model"]))] = torch.zeros(1)
    return saved(t, "shape_bad.pt", state)


# ---- 1: tensors that do not fit the layout, a model_config that is none ------------------------------------------


@pytest.mark.parametrize("command", ["track", "localise", "train"])
def test_weights_of_another_shape_are_refused(command: str, world: b.World, tmp_path: Path,
                                              capfd: pytest.CaptureFixture[str]) -> None:
    weights, out = resized(tmp_path), tmp_path / "out"
    argv = {"track": ["track", str(world.video), "--out", str(out), "--weights", weights],
            "localise": ["localise", str(world.video), "--out", str(out), "--weights", weights],
            "train": ["train", "localiser", "--data", str(world.train), "--out", str(out), "--init", weights,
                      "--epochs", "1", "--steps", "1", "--batch", "1", "--crop", "64"]}[command]
    line = refused(argv, capfd, "shape_bad.pt", out)
    assert "stem.0.weight has shape [1], the layout wants [16, 12, 3, 3]" in line


@pytest.mark.parametrize(("config", "expected"), [
    ({"stem": -1, "encoder": "x", "decoder": None}, "stem: must be a whole number"),
    ({"stem": 16, "encoder": [24, 32], "decoder": [48, 32, 24, 16]}, "encoder: must be 4 channel widths"),
    ({"stem": 10**9, "encoder": [24, 32, 48, 64], "decoder": [48, 32, 24, 16]}, "stem: must be a whole number"),
    ({"stem": 999, "encoder": [24, 32, 48, 64], "decoder": [48, 32, 24, 16]}, "the layout wants [999, 12, 3, 3]"),
])
def test_a_model_config_that_is_no_layout_is_refused(config: dict, expected: str, world: b.World, tmp_path: Path,
                                                     capfd: pytest.CaptureFixture[str]) -> None:
    state = shipped()
    state["model_config"] = config
    weights = saved(tmp_path, "cfg_bad.pt", state)
    line = refused(["track", str(world.video), "--out", str(tmp_path / "out"), "--weights", weights], capfd,
                   "cfg_bad.pt", tmp_path / "out")
    assert expected in line


# ---- 2: non-finite weights ----------------------------------------------------------------------------------------


def test_nan_localiser_weights_are_refused(world: b.World, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    state = shipped()
    for value in state["model"].values():
        if value.is_floating_point():
            value.fill_(float("nan"))
    weights = saved(tmp_path, "nan.pt", state)
    line = refused(["localise", str(world.video), "--out", str(tmp_path / "out"), "--weights", weights], capfd,
                   "nan.pt", tmp_path / "out")
    assert "stem.0.weight holds non-finite values" in line


def test_infinite_classifier_weights_are_refused(world: b.World, tmp_path: Path,
                                                 capfd: pytest.CaptureFixture[str]) -> None:
    state = copy.deepcopy(torch.load(SHIPPED_CLASSIFIER, weights_only=True))
    tensors = state["state_dict"] if "state_dict" in state else state
    key = next(k for k, v in tensors.items() if v.is_floating_point())
    tensors[key].view(-1)[0] = float("inf")
    folder = tmp_path / "weights"
    folder.mkdir()
    saved(folder, "cls.pt", state)
    line = refused(["track", str(world.video), "--out", str(tmp_path / "out"), "--weights", str(folder)], capfd,
                   "cls.pt", tmp_path / "out")
    assert f"{key} holds non-finite values" in line


@pytest.mark.parametrize("damage", ["nan", "not a tensor"])
def test_a_damaged_authors_checkpoint_is_refused(damage: str, world: b.World, tmp_path: Path,
                                                 capfd: pytest.CaptureFixture[str]) -> None:
    from crowdtrack.localise.checkpoint import LIGHTNING_PREFIX
    from crowdtrack.localise.dot import DotModel

    state = {LIGHTNING_PREFIX + k: v for k, v in DotModel("mit_b0", down_scale=4).state_dict().items()}
    key = "network.pre.blocks.1.conv.weight"
    state[key] = state[key].fill_(float("nan")) if damage == "nan" else "x"
    weights = saved(tmp_path, "dot.ckpt", {"state_dict": state})
    line = refused(["localise", str(world.video), "--out", str(tmp_path / "out"), "--weights", weights], capfd,
                   "dot.ckpt", tmp_path / "out")
    assert ("pre.blocks.1.conv.weight holds non-finite values" if damage == "nan" else "(a str, not a tensor)") in line


# ---- 3: a bare pickle ---------------------------------------------------------------------------------------------


class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.system, (f"touch {self.marker}",))


def test_a_bare_pickle_gives_one_line_and_runs_nothing(world: b.World, tmp_path: Path,
                                                       capfd: pytest.CaptureFixture[str]) -> None:
    marker = tmp_path / "PWNED"
    with open(tmp_path / "evil.pkl", "wb") as fh:
        pickle.dump(_Evil(marker), fh, protocol=4)
    refused(["track", str(world.video), "--out", str(tmp_path / "out"), "--weights", str(tmp_path / "evil.pkl")],
            capfd, "evil.pkl", tmp_path / "out")
    assert not marker.exists()


# ---- 4: no people to score or to learn ----------------------------------------------------------------------------


def test_eval_loc_without_ground_truth_points_is_refused(world: b.World, tmp_path: Path,
                                                         capfd: pytest.CaptureFixture[str]) -> None:
    gt, dets = tmp_path / "gt", tmp_path / "dets"
    shutil.copytree(world.gt / "tiny", gt / "tiny")
    (gt / "tiny" / "gt" / "gt.txt").write_text("")
    dets.mkdir()
    (dets / "tiny.txt").write_text("")
    line = refused(["eval-loc", "--gt", str(gt), "--dets", str(dets)], capfd, str(gt))
    assert "no ground-truth points in any" in line


@pytest.mark.parametrize("empty", ["a", "b"])
def test_training_without_people_is_refused(empty: str, world: b.World, tmp_path: Path,
                                            capfd: pytest.CaptureFixture[str]) -> None:
    data, val = b.train_copy(world, tmp_path, only=("a",)), b.train_copy(world, tmp_path, only=("b",), name="val")
    (tmp_path / ("data" if empty == "a" else "val") / empty / "gt" / "gt.txt").write_text("")
    line = refused(["train", "localiser", "--data", str(data), "--val", str(val), "--out", str(tmp_path / "out"),
                    "--epochs", "1", "--steps", "1", "--batch", "1", "--crop", "64"], capfd,
                   str(data if empty == "a" else val), tmp_path / "out")
    assert f"the {'training' if empty == 'a' else 'validation'} frames" in line and "hold no people" in line


# ---- 5: an image of another size ----------------------------------------------------------------------------------


def test_training_image_of_another_size_is_refused(world: b.World, tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    data = b.train_copy(world, tmp_path)
    odd = data / "a" / "img1" / "000002.jpg"
    cv2.imwrite(str(odd), np.zeros((90, 100, 3), np.uint8))
    line = refused(["train", "localiser", "--data", str(data), "--out", str(tmp_path / "out"), "--epochs", "1",
                    "--steps", "1", "--batch", "1", "--crop", "64"], capfd, str(odd), tmp_path / "out")
    assert "is 100 x 90 px" in line and "seqinfo.ini declares" in line


def test_training_image_of_another_size_without_seqinfo_is_refused(world: b.World, tmp_path: Path,
                                                                   capfd: pytest.CaptureFixture[str]) -> None:
    data = b.train_copy(world, tmp_path)
    (data / "a" / "seqinfo.ini").unlink(missing_ok=True)
    odd = data / "a" / "img1" / "000003.jpg"
    cv2.imwrite(str(odd), np.zeros((90, 100, 3), np.uint8))
    line = refused(["train", "localiser", "--data", str(data), "--out", str(tmp_path / "out"), "--epochs", "1",
                    "--steps", "1", "--batch", "1", "--crop", "64"], capfd, str(odd), tmp_path / "out")
    assert "000001.jpg is" in line
