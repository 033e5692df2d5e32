"""``crowdtrack train classifier`` end to end on two tiny simulated clips, and its sampling."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.errors import ConfigError
from crowdtrack.io.weights import load_classifier
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset
from crowdtrack.track.classify_train import ClassifierTrainConfig, spread_negatives


def test_negatives_are_spread_out_and_clear_of_people() -> None:
    rng = np.random.default_rng(0)
    people = rng.uniform(0, [640, 360], (80, 2))
    negatives = spread_negatives(people, 640, 360, 80, 20.0, rng)
    assert len(negatives) == 80
    gap = np.hypot(*(negatives[:, None] - people[None]).transpose(2, 0, 1)).min(axis=1)
    assert gap.min() >= 20.0
    # spread: every quarter of the image holds some (random points would too, but rarely this evenly)
    quarter = (negatives[:, 0] > 320).astype(int) * 2 + (negatives[:, 1] > 180)
    assert np.bincount(quarter, minlength=4).min() >= 10
    assert len(spread_negatives(people, 640, 360, 0, 20.0, rng)) == 0


def test_bad_training_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match="epochs"):
        ClassifierTrainConfig(epochs=0)


def test_training_on_simulated_clips_writes_weights_and_reports_per_class(tmp_path: Path) -> None:
    config, base = load_preset("dronecrowd-like")
    config = replace(config, frames=8)  # 200 people a frame at 100 m: plenty of crops in a few frames
    for name, seed in (("a", 1), ("b", 2)):
        simulate_clip(config, seed, tmp_path / "data" / name, base, images=True)
        (tmp_path / "data" / name / config.name).rename(tmp_path / "data" / f"clip-{name}")
    out = tmp_path / "cls.pt"
    result = CliRunner().invoke(app, ["train", "classifier", "--data", str(tmp_path / "data"), "--out", str(out),
                                      "--epochs", "6", "--every", "2", "--batch", "32",
                                      "--json", str(tmp_path / "acc.json")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "acc.json").read_text())
    assert set(report) == {"background", "person", "total", "crops"} and report["crops"] > 100
    assert report["total"] > 0.7  # six short epochs on one short clip: well above chance
    assert load_classifier(out).channels == "rgb"
    # fine-tuned from the shipped weights: their channel order kept, the accuracy before reported
    tuned = tmp_path / "tuned.pt"
    result = CliRunner().invoke(app, ["train", "classifier", "--data", str(tmp_path / "data"), "--out", str(tuned),
                                      "--epochs", "1", "--every", "2", "--batch", "32", "--init", "shipped",
                                      "--json", str(tmp_path / "tuned.json")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "tuned.json").read_text())
    assert {"before_total", "before_person", "before_background"} <= set(report)
    assert report["before_total"] > 0.7 and report["total"] > 0.7  # the shipped weights already know people
    assert load_classifier(tuned).channels == load_classifier().channels
    assert not np.array_equal(load_classifier(tuned).net.fc.weight.detach().numpy(),
                              load_classifier().net.fc.weight.detach().numpy())
    missing = CliRunner().invoke(app, ["train", "classifier", "--data", str(tmp_path / "none"), "--out", str(out)])
    assert missing.exit_code == 2 and "no such training folder" in missing.output
