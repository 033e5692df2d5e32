"""``crowdtrack train classifier`` refuses with one line and exit code 2, before training and before anything is
written: training or validation frames without people (the accuracy on people would be NaN, and --json could
not hold it), a seed torch cannot take, and out-of-range options named as the user typed them (``--batch``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.cli import bad_inputs as b
from tests.cli.test_bad_inputs import run_in_process


def no_people(w: b.World, t: Path) -> Path:
    """A training folder of one sequence whose gt.txt is empty."""
    folder = t / "nopeople"
    shutil.copytree(w.train / "a", folder / "a")
    (folder / "a" / "gt" / "gt.txt").write_text("", encoding="utf-8")
    return folder


def refused(argv: list[str], capfd: pytest.CaptureFixture[str], names: str, *absent: Path) -> str:
    """Run ``train classifier argv``; assert exit code 2, one stderr line naming ``names``, nothing at ``absent``
    and no training output."""
    out = run_in_process(["train", "classifier", "--epochs", "1", *argv], capfd)
    line = b.refused(out, names)
    assert not any(path.exists() for path in absent), absent
    assert "epoch" not in out.stdout and "crops" not in out.stdout, out.stdout
    return line


def test_training_frames_without_people_are_refused(world: b.World, tmp_path: Path,
                                                    capfd: pytest.CaptureFixture[str]) -> None:
    data, out, report = no_people(world, tmp_path), tmp_path / "w.pt", tmp_path / "np.json"
    line = refused(["--data", str(data), "--out", str(out), "--json", str(report)], capfd, str(data), out, report)
    assert "training frames" in line and "no people" in line


def test_validation_frames_without_people_are_refused(world: b.World, tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    val, out = no_people(world, tmp_path), tmp_path / "w.pt"
    line = refused(["--data", str(world.train), "--val", str(val), "--out", str(out)], capfd, str(val), out)
    assert "validation frames" in line and "no people" in line


@pytest.mark.parametrize("seed", ["99999999999999999999999", str(2**32)])
def test_a_seed_torch_cannot_take_is_refused(seed: str, world: b.World, tmp_path: Path,
                                             capfd: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "w.pt"
    line = refused(["--data", str(world.train), "--seed", seed, "--out", str(out)], capfd, "--seed", out)
    assert "from 0 to 4,294,967,295" in line


@pytest.mark.parametrize(("option", "value"), [("--batch", "100000000"), ("--epochs", "10000000"),
                                               ("--lr", "-1"), ("--every", "10000000")])
def test_an_option_out_of_range_is_named_as_typed(option: str, value: str, world: b.World, tmp_path: Path,
                                                  capfd: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "w.pt"
    line = refused(["--data", str(world.train), option, value, "--out", str(out)], capfd, f"error: {option}: ", out)
    assert "must be" in line


@pytest.mark.parametrize(("option", "value"), [("--seed", "99999999999999999999999"), ("--seed", str(2**32)),
                                               ("--batch", "100000000"), ("--lr", "-1")])
def test_the_localisers_training_options_are_named_as_typed(option: str, value: str, world: b.World, tmp_path: Path,
                                                              capfd: pytest.CaptureFixture[str]) -> None:
    # the seed ended in torch's overflow traceback; the others named the config's fields (batch:, lr:)
    out = run_in_process(["train", "localiser", "--data", str(world.train), option, value, "--out",
                          str(tmp_path / "o")], capfd)
    b.refused(out, f"crowdtrack: error: {option}: ")
    assert not (tmp_path / "o").exists()
