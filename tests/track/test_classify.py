"""The crop classifier (CLS): the authors' weights and preprocessing, batching, and the tracker's validation."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.weights import load_classifier, save_classifier
from crowdtrack.track.classify import CropClassifier, CropNet, crops, object_radius
from crowdtrack.track.config import TrackerConfig, with_overrides
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext

WEIGHTS = Path(__file__).parents[2] / "../shared/weights"
AUTHORS = sorted(WEIGHTS.glob("cls_*_authors.pth"))
needs_weights = pytest.mark.skipif(not AUTHORS, reason="../shared/weights not here")


def _authors_predict(net: torch.nn.Module, frame_bgr: np.ndarray, x: int, y: int, r: int) -> float:
    """The authors' ``Classificator.predict`` written out: ROI of half-side int(1.5 r), clipped, cv2.resize,
    / 255, CHW, their SimpleCNN (conv, ReLU, pool twice, linear, sigmoid) in plain torch functions."""
    h = int(r * 1.5)
    x1, y1 = max(0, x - h), max(0, y - h)
    x2, y2 = min(frame_bgr.shape[1], x + h), min(frame_bgr.shape[0], y + h)
    roi = cv2.resize(frame_bgr[y1:y2, x1:x2], (48, 48)) / 255.0
    t = torch.tensor(np.transpose(roi, (2, 0, 1))[None]).float()
    sd = net.state_dict()
    t = torch.nn.functional.max_pool2d(torch.relu(torch.nn.functional.conv2d(t, sd["conv1.weight"], sd["conv1.bias"],
                                                                             padding=1)), 2)
    t = torch.nn.functional.max_pool2d(torch.relu(torch.nn.functional.conv2d(t, sd["conv2.weight"], sd["conv2.bias"],
                                                                             padding=1)), 2)
    return float(torch.sigmoid(t.reshape(1, -1) @ sd["fc.weight"].T + sd["fc.bias"])[0, 0])


@needs_weights
@pytest.mark.parametrize("path", AUTHORS, ids=lambda p: p.stem)
def test_authors_weights_give_their_output_on_their_crops(path: Path) -> None:
    classifier = load_classifier(path)
    assert classifier.channels == "bgr"
    rng = np.random.default_rng(1)
    image = cv2.GaussianBlur(rng.integers(0, 255, (300, 400, 3), dtype=np.uint8), (0, 0), 1.5)
    xy = np.concatenate([rng.uniform([0, 0], [400, 300], (60, 2)), [[0.5, 0.5], [399.9, 299.9], [3.2, 150.0]]])
    got = classifier.probabilities(image, xy, 10.0)
    want = [_authors_predict(classifier.net, image[:, :, ::-1].copy(), int(x), int(y), 10) for x, y in xy]
    assert np.abs(got - want).max() < 0.015  # OpenCV's 8-bit fixed-point resize against float sampling
    batch = crops(image, xy, 10.0, bgr=True).numpy()
    for i in (0, 60, 61, 62):
        x, y = (int(v) for v in xy[i])
        h = 15
        roi = image[max(0, y - h):min(300, y + h), max(0, x - h):min(400, x + h), ::-1]
        ref = np.transpose(cv2.resize(np.ascontiguousarray(roi), (48, 48)), (2, 0, 1)) / 255.0
        assert np.abs(batch[i] - ref).max() <= 1.0 / 255 + 1e-6  # within one grey level


def test_crops_follow_the_altitude_aware_radius_and_the_border() -> None:
    assert object_radius(None) == 10.0 and object_radius(120.0) == 10.0 and object_radius(40.0) == 25.0
    image = np.zeros((100, 100, 3), np.uint8)
    image[40:60, 40:60] = 255  # a 20 px white square centred at (50, 50)
    inside = crops(image, np.array([[50.0, 50.0]]), radius=6.0)  # half-side 9: all white
    assert inside.min() > 1.0 - 1e-5
    wide = crops(image, np.array([[50.0, 50.0]]), radius=20.0)  # half-side 30: white in the middle only
    assert wide[0, :, 24, 24].min() > 1.0 - 1e-5 and wide[0, :, 0, 0].max() < 1e-5
    assert crops(image, np.array([[-30.0, 500.0]]), 10.0).shape == (1, 3, 48, 48)  # far outside: its nearest pixel


def test_bad_weight_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such"):
        load_classifier(tmp_path / "missing.pth")
    (tmp_path / "junk.pth").write_bytes(b"not torch")
    with pytest.raises(InputError, match="not a PyTorch"):
        load_classifier(tmp_path / "junk.pth")
    torch.save({"conv1.weight": torch.zeros(3)}, tmp_path / "other.pth")
    with pytest.raises(InputError, match="not the crop classifier"):
        load_classifier(tmp_path / "other.pth")


def test_our_checkpoints_round_trip_with_their_channel_order(tmp_path: Path) -> None:
    torch.manual_seed(0)
    ours = CropClassifier(CropNet().eval(), "rgb")
    save_classifier(ours, tmp_path / "cls.pt")
    back = load_classifier(tmp_path / "cls.pt")
    assert back.channels == "rgb"
    image = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    xy = np.array([[20.0, 30.0], [40.0, 10.0]])
    assert np.allclose(back.probabilities(image, xy, 10.0), ours.probabilities(image, xy, 10.0))


class _Brightness:
    """A stand-in classifier: the probability is the image's brightness at the point (0..1); counts its calls."""

    def __init__(self) -> None:
        self.calls: list[int] = []

    def probabilities(self, image: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
        self.calls.append(len(xy))
        x, y = np.floor(xy).astype(int).T
        return image[y, x, 0] / 255.0


def test_the_tracker_confirms_what_the_classifier_accepts_and_drops_the_rest() -> None:
    image = np.zeros((100, 200, 3), np.uint8)
    image[:, :100] = 230  # a person-like left half (0.9), clutter on the right (0)
    fake = _Brightness()
    tracker = Tracker(with_overrides(TrackerConfig(classify=True),
                                     {"confirmation.min_hits": 10}), classifier=fake)  # type: ignore[arg-type]
    pts = np.array([[50.0, 50.0], [150.0, 50.0]])
    shown = []
    for f in range(1, 13):
        out = tracker.step(FrameContext.of(f, pts, image=image))
        shown.append(sorted(np.floor(out.xy[:, 0]).astype(int).tolist()))
    assert shown[8] == [] and shown[9] == [50]  # confirmed at its 10th match; the clutter never shown
    assert shown[11] == [50]
    assert fake.calls == [2, 2, 2]  # at matches 8, 9 and 10, both tracks in one batch
    assert len(tracker.out_id) == 2 and tracker.hits.tolist() == [12, 2]  # the clutter's track was dropped, reborn


def test_classification_needs_its_classifier_and_the_image() -> None:
    with pytest.raises(ConfigError, match="classifier"):
        Tracker(TrackerConfig(classify=True))
    with pytest.raises(ConfigError, match="min_hits"):
        with_overrides(TrackerConfig(classify=True), {"confirmation.min_hits": 1})
    tracker = Tracker(with_overrides(TrackerConfig(classify=True),
                                     {"confirmation.min_hits": 3}), classifier=_Brightness())  # type: ignore[arg-type]
    tracker.step(FrameContext.of(1, [[5.0, 5.0]]))
    with pytest.raises(ValueError, match="image"):
        tracker.step(FrameContext.of(2, [[5.0, 5.0]]))


@pytest.mark.parametrize("preset_name", ["dronecrowd-like", "upcount-like"])
def test_shipped_weights_accept_people_and_reject_the_simulators_clutter(preset_name: str) -> None:
    """On frames of a seed never trained on: most people above the paper's 0.8, most clutter below it
    (dronecrowd-like: 93 % of 616 people and 6 % of 81 clutter spots above 0.8; upcount-like 92 % of 75
    and 14 % of 14)."""
    from crowdtrack.geo.camera import project
    from crowdtrack.sim.clip import plan
    from crowdtrack.sim.config import load_preset
    from crowdtrack.sim.render import Appearance, Renderer

    classifier = load_classifier()
    config, base = load_preset(preset_name)
    flight, crowd, scene = plan(config, 503, base)
    intr = config.camera.intrinsics
    renderer = Renderer(scene, intr, config.look, config.imaging, seed=503)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(503))
    people, clutter = [], []
    for f in (5, 60, 120):
        here = crowd.present[f]
        ids = crowd.ids[f][here]
        image, heads, in_image, visible = renderer.render(
            flight.at(f), crowd.xy[f][here], crowd.heading[f][here], crowd.moving[f][here],
            Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids]), f, flight.at(f - 1))
        uv, depth = project(intr, flight.at(f), np.column_stack([scene.clutter_xy, np.zeros(len(scene.clutter_xy))]))
        seen = (depth > 0) & (uv >= 0).all(axis=1) & (uv[:, 0] < intr.width) & (uv[:, 1] < intr.height)
        radius = object_radius(float(flight.alt_m[f]))
        people.append(classifier.probabilities(image, heads[in_image & visible], radius))
        clutter.append(classifier.probabilities(image, uv[seen], radius))
    p, c = np.concatenate(people), np.concatenate(clutter)
    assert len(c) >= 10
    assert (p > 0.8).mean() > 0.7 and np.median(p) > 0.9
    assert (c > 0.8).mean() < 0.2 and np.median(c) < 0.5
