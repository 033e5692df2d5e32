"""DOT-lite, the heatmap targets and peak finding, the DOT loss, and a short training run."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.training_data import read_labelled_frames
from crowdtrack.io.weights import load_localiser
from crowdtrack.jobs.train import train_localiser
from crowdtrack.localise.dot_lite import DotLite, fold_input_normalisation, fuse_for_inference
from crowdtrack.localise.losses import _greedy, focal_loss
from crowdtrack.localise.postprocess import heatmap_target, peak_mask, peak_pixels, peaks
from crowdtrack.localise.train import RGB_MEAN, RGB_STD, TrainConfig, normalise
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset


def test_target_stamps_merge_by_maximum() -> None:
    t = heatmap_target(np.array([[2.0, 2.0], [6.0, 2.0], [100.0, 1.0]]), (16, 8), (8, 4))
    assert t[1, 1] == 1.0 and t[1, 3] == 1.0  # mask pixel int(x / 2), int(y / 2); the third is outside
    assert t[1, 2] == pytest.approx(np.exp(-2))  # between the two: the maximum, not the sum
    assert t[0, 0] == pytest.approx(np.exp(-4))
    assert t.sum() == pytest.approx(2 + 2 * 4 * np.exp(-2) + 8 * np.exp(-4) - np.exp(-2) - 2 * np.exp(-4), abs=1e-6)


def test_peaks_keep_plateaus_and_apply_the_threshold_strictly() -> None:
    logit = torch.full((1, 1, 6, 6), -10.0)
    logit[0, 0, 1, 1] = logit[0, 0, 1, 2] = 1.0  # a tie: both kept
    logit[0, 0, 4, 4] = float(np.log(0.2 / 0.8))  # exactly 0.2: dropped (p > 0.2)
    logit[0, 0, 4, 1] = 0.5
    logit[0, 0, 4, 2] = 0.4  # beside a higher one: suppressed
    found = peaks(logit, (12, 12))[0]
    assert sorted(map(tuple, found[:, :2].tolist())) == [(2.0, 2.0), (2.0, 8.0), (4.0, 2.0)]
    assert found[:, 2].max() == pytest.approx(1 / (1 + np.exp(-1.0)))


def test_saturated_neighbours_are_both_peaks_as_in_the_authors_code() -> None:
    logit = torch.full((1, 1, 4, 4), -9.0)
    logit[0, 0, 1, 1], logit[0, 0, 1, 2] = 20.0, 18.0  # different logits, the same float32 probability 1
    assert len(peaks(logit, (8, 8))[0]) == 2


def test_dot_lite_outputs_and_folded_batch_norm() -> None:
    torch.manual_seed(0)
    model = DotLite()
    model.train()
    with torch.no_grad():
        model(torch.randn(2, 3, 64, 64))  # batch-norm statistics that are not the identity
    model.eval()
    x = torch.randn(1, 3, 96, 128)
    with torch.inference_mode():
        logits, feats = model(x)
        fused = fuse_for_inference(copy.deepcopy(model))
        fused_logits, fused_feats = fused(x.contiguous(memory_format=torch.channels_last))
    assert [tuple(lg.shape) for lg in logits] == [(1, 1, 48, 64)] and tuple(feats.shape) == (1, 16, 48, 64)
    assert feats.min() >= 0
    torch.testing.assert_close(fused_feats, feats, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(fused_logits[0], logits[0], atol=1e-5, rtol=1e-4)
    assert 200_000 < sum(p.numel() for p in model.parameters()) < 300_000
    folded = fold_input_normalisation(copy.deepcopy(fused), RGB_MEAN, RGB_STD)  # raw BGR 0-255 in, the same out
    bgr = np.random.default_rng(2).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    with torch.inference_mode():
        want = fused(normalise(bgr[..., ::-1].copy())[None].contiguous(memory_format=torch.channels_last))
        got = folded(torch.from_numpy(bgr).permute(2, 0, 1)[None].float())
        got_uint8 = folded(torch.from_numpy(bgr).permute(2, 0, 1)[None])  # as the Localiser passes frames
    torch.testing.assert_close(got[1], want[1], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(got[0][0], want[0][0], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(got_uint8[0][0], got[0][0], atol=0, rtol=0)


def test_focal_loss_and_greedy_matching() -> None:
    target = torch.zeros(1, 1, 3, 3)
    target[0, 0, 1, 1] = 1.0
    perfect = torch.full((1, 1, 3, 3), -12.0)
    perfect[0, 0, 1, 1] = 12.0
    assert float(focal_loss(perfect, target)) < 1e-4 < float(focal_loss(torch.zeros(1, 1, 3, 3), target))
    correct, best = _greedy(np.array([[0.9, 0.6], [0.8, 0.1], [0.2, 0.3]]))
    assert correct.tolist() == [True, False, False]  # gt 0 goes to prediction 0; gt 1's only candidate is taken
    assert best.tolist() == [0.9, 0.8, 0.3]


def test_a_short_training_run_lowers_the_loss(tmp_path: Path) -> None:
    config, base = load_preset("tiny")
    simulate_clip(config, 1, tmp_path / "train", base, images=True)
    simulate_clip(replace(config, frames=4), 2, tmp_path / "val", base, images=True)
    assert len(read_labelled_frames(tmp_path / "train")) == 60
    losses: list[dict[str, float]] = []
    cfg = TrainConfig(epochs=2, steps_per_epoch=12, batch=4, crop=128, seed=3, augment="classic")
    report = train_localiser(tmp_path / "train", tmp_path / "val", tmp_path / "ckpt", cfg, log=lambda _: None,
                 progress=lambda step, total, parts: losses.append(parts))
    first, last = losses[:4], losses[-4:]
    assert np.mean([p["loss"] for p in last]) < 0.9 * np.mean([p["loss"] for p in first])
    # 0.74-0.75 on an AMD EPYC with OpenCV 4.14 and 5.1 (the rendered clip's last grey levels
    # differ between machines and releases), below 0.7 where the test was written
    assert np.mean([p["focal"] for p in last]) < 0.8 * np.mean([p["focal"] for p in first])
    assert Path(report["best"]).exists() and (tmp_path / "ckpt" / "last.pt").exists()
    assert set(report) >= {"before_lmap", "before_ap10", "best_lmap", "best_ap10"}


def test_training_data_must_exist_and_be_named_by_frame(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="img1"):
        read_labelled_frames(tmp_path)
    (tmp_path / "seq" / "img1").mkdir(parents=True)
    (tmp_path / "seq" / "gt").mkdir()
    (tmp_path / "seq" / "gt" / "gt.txt").write_text("1,1,10,10,20,20,1,-1,-1,-1\n")
    (tmp_path / "seq" / "img1" / "000001.png").write_bytes(b"")  # every image is checked up front
    with pytest.raises(InputError, match="not a readable image"):
        read_labelled_frames(tmp_path)
    cv2.imwrite(str(tmp_path / "seq" / "img1" / "000001.png"), np.zeros((8, 8, 3), np.uint8))  # png is read too
    assert len(read_labelled_frames(tmp_path)) == 1
    (tmp_path / "seq" / "img1" / "cover.jpg").write_bytes(b"")
    with pytest.raises(InputError, match="frame numbers"):
        read_labelled_frames(tmp_path)


def test_without_a_validation_folder_the_last_sequence_is_held_out(tmp_path: Path) -> None:
    config, base = load_preset("tiny")
    for name in ("a", "b"):
        simulate_clip(replace(config, frames=3, name=name), 1, tmp_path, base, images=True)
    train_part = read_labelled_frames(tmp_path, skip_last=True)
    held_out = read_labelled_frames(tmp_path, only_last=True)
    assert {n.split("/")[0] for n in train_part.names} == {"a"}
    assert {n.split("/")[0] for n in held_out.names} == {"b"}
    simulate_clip(replace(config, frames=2, name="c"), 1, tmp_path / "single", base, images=True)
    with pytest.raises(InputError, match="two sequences"):
        read_labelled_frames(tmp_path / "single", skip_last=True)


def _checkpoint(tmp_path: Path) -> Path:
    from dataclasses import asdict

    from crowdtrack.localise.dot_lite import DotLiteConfig

    torch.manual_seed(1)
    path = tmp_path / "lite.pt"
    torch.save({"architecture": "dot-lite", "model_config": asdict(DotLiteConfig()), "model": DotLite().state_dict()},
               path)
    return path


def test_localiser_pads_tiles_and_refuses_bad_input(tmp_path: Path) -> None:
    from crowdtrack.localise.infer import Localiser

    loc = load_localiser(_checkpoint(tmp_path), threshold=0.0)
    frame = np.random.default_rng(0).integers(0, 255, (200, 330, 3), dtype=np.uint8)  # not multiples of 32
    points, feats = loc(frame)
    assert feats.shape == (16, 100, 165) and feats.dtype == np.float32
    assert ((points[:, 0] < 330) & (points[:, 1] < 200)).all() and len(points) > 0
    tiled = Localiser(loc.model, threshold=0.0, tile=192, tile_overlap=64)
    t_points, t_feats = tiled(frame)
    assert t_feats.shape == feats.shape and np.abs(t_feats).sum(axis=0).min() > 0  # every pixel covered
    with pytest.raises(ConfigError, match="overlap"):
        Localiser(loc.model, tile=320, tile_overlap=192)
    with pytest.raises(InputError, match="uint8"):
        loc(frame.astype(np.float32))
    with pytest.raises(InputError, match="no such localiser weights"):
        load_localiser(tmp_path / "none.pt")


def test_localise_a_video_writes_detections_and_features(tmp_path: Path) -> None:
    from crowdtrack.io.mot import read_mot
    from crowdtrack.jobs.localise_video import localise_video

    config, base = load_preset("tiny")
    clip = simulate_clip(replace(config, frames=3), 4, tmp_path, base)
    path = localise_video(load_localiser(_checkpoint(tmp_path), threshold=0.0), clip / "tiny.mp4",
                          tmp_path / "dets", features=True, batch=2)  # batches of 2, then 1
    dets = read_mot(path, what="detection", unique_ids=False)
    assert (dets.id == -1).all()  # as MOTChallenge det.txt files
    assert set(dets.frame.tolist()) == {1, 2, 3}
    assert len(np.load(tmp_path / "dets" / "tiny_features.npz").files) == 3


def test_localiser_runs_the_papers_dot_too() -> None:
    from crowdtrack.localise.dot import DotModel
    from crowdtrack.localise.infer import Localiser

    torch.manual_seed(0)
    loc = Localiser(DotModel("mit_b0", down_scale=2), threshold=0.0)
    points, feats = loc(np.random.default_rng(1).integers(0, 255, (120, 150, 3), dtype=np.uint8))
    assert feats.shape == (16, 60, 75)
    assert len(points) and (points[:, 0] < 150).all() and (points[:, 1] < 120).all()


def test_a_file_that_is_no_checkpoint_is_refused(tmp_path: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    with pytest.raises(InputError, match="junk.pt"):
        load_localiser(junk)


def test_training_resumes_exactly(tmp_path: Path) -> None:
    """Two epochs in one go, or one epoch and a resume from its last.pt: the same weights."""
    config, base = load_preset("tiny")
    simulate_clip(replace(config, frames=8), 1, tmp_path / "data", base, images=True)
    cfg = TrainConfig(epochs=2, steps_per_epoch=3, batch=2, crop=64, seed=5)
    train_localiser(tmp_path / "data", tmp_path / "data", tmp_path / "whole", cfg, log=lambda _: None)

    def crash_in_epoch_two(step: int, total: int, parts: dict[str, float]) -> None:
        if step == cfg.steps_per_epoch + 1:
            raise KeyboardInterrupt  # the run dies after the first epoch's checkpoint

    with pytest.raises(KeyboardInterrupt):
        train_localiser(tmp_path / "data", tmp_path / "data", tmp_path / "half", cfg, log=lambda _: None,
              progress=crash_in_epoch_two)
    train_localiser(tmp_path / "data", tmp_path / "data", tmp_path / "half", cfg, resume=tmp_path / "half" / "last.pt",
          log=lambda _: None)
    whole = torch.load(tmp_path / "whole" / "last.pt", weights_only=True)["model"]
    resumed = torch.load(tmp_path / "half" / "last.pt", weights_only=True)["model"]
    assert all(torch.equal(whole[k], resumed[k]) for k in whole)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 3), st.integers(1, 12), st.integers(1, 12))
def test_sparse_peaks_are_the_dense_max_pool_peaks(seed: int, batch: int, h: int, w: int) -> None:
    rng = np.random.default_rng(seed)
    prob = torch.from_numpy(rng.choice([0.0, 0.1, 0.2, 0.3, 0.5, 0.9, 1.0], size=(batch, 1, h, w))
                            .astype(np.float32))  # few levels: plateaus and ties at the threshold
    want = torch.nonzero(peak_mask(prob, 0.2)[:, 0], as_tuple=True)
    got = peak_pixels(prob, 0.2)
    assert all(torch.equal(a, b) for a, b in zip(got, want, strict=True))


def test_a_batch_gives_what_single_frames_give(tmp_path: Path) -> None:
    loc = load_localiser(_checkpoint(tmp_path), threshold=0.0)
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 255, (100, 170, 3), dtype=np.uint8) for _ in range(3)]
    together = loc.batch(frames)
    for frame, (points, feats) in zip(frames, together, strict=True):
        one_points, one_feats = loc(frame)
        np.testing.assert_array_equal(points[:, :2], one_points[:, :2])
        np.testing.assert_allclose(feats, one_feats, atol=1e-4)
    with pytest.raises(InputError, match="one size"):
        loc.batch([frames[0], frames[0][:50]])
    assert loc.batch([]) == []


def test_the_wide_augmentation_keeps_the_points_on_their_people() -> None:
    """Bright dots at the labelled points stay under the points through every warp and effect."""
    from crowdtrack.localise.augment import wide_crop

    rng = np.random.default_rng(4)
    pts = rng.uniform(40, 460, (30, 2))
    image = np.full((500, 500, 3), 40, np.uint8)
    for x, y in pts.astype(int):
        image[y - 3:y + 4, x - 3:x + 4] = 250
    for _ in range(40):
        crop, moved = wide_crop(image, pts, 128, rng)
        assert crop.shape == (128, 128, 3) and ((moved >= 0) & (moved < 128)).all()
        if len(moved):
            grey = crop.astype(float).mean(axis=2)
            at = grey[moved[:, 1].astype(int), moved[:, 0].astype(int)]
            assert np.median(at) > np.median(grey) + 20  # a dot under the point, brighter than the crop


def test_fine_tuning_starts_from_the_shipped_weights_and_reports_before_and_after(tmp_path: Path) -> None:
    config, base = load_preset("tiny")
    simulate_clip(replace(config, frames=10), 8, tmp_path / "data", base, images=True)
    cfg = TrainConfig(epochs=1, steps_per_epoch=3, batch=2, crop=96, seed=1, lr=5e-4)
    report = train_localiser(tmp_path / "data", None, tmp_path / "tuned", cfg, init="shipped", log=lambda _: None)
    assert report["init"] == "shipped" and report["best_lmap"] >= report["before_lmap"]
    assert load_localiser(tmp_path / "tuned" / "best.pt") is not None
    doc = json.loads((tmp_path / "tuned" / "train.json").read_text())
    assert doc["before_ap10"] == report["before_ap10"]
    with pytest.raises(InputError, match="not a DOT-lite checkpoint"):
        torch.save({"epoch": 1}, tmp_path / "other.pt")
        train_localiser(tmp_path / "data", None, tmp_path / "x", cfg, init=tmp_path / "other.pt", log=lambda _: None)


def test_fine_tuning_keeps_the_starting_weights_layout(tmp_path: Path) -> None:
    """Weights of other widths than the default (a thinner network a user trained) are fine-tuned as
    they are, and the result records their layout."""
    from dataclasses import asdict

    from crowdtrack.localise.dot_lite import DotLite, DotLiteConfig

    config, base = load_preset("tiny")
    simulate_clip(replace(config, frames=10), 8, tmp_path / "data", base, images=True)
    thin = DotLiteConfig(8, (12, 16, 24, 32), (24, 16, 12, 16))
    torch.save({"architecture": "dot-lite", "model_config": asdict(thin), "model": DotLite(thin).state_dict()},
               tmp_path / "thin.pt")
    cfg = TrainConfig(epochs=1, steps_per_epoch=2, batch=2, crop=96, seed=1, lr=5e-4)
    train_localiser(tmp_path / "data", None, tmp_path / "tuned", cfg, init=tmp_path / "thin.pt", log=lambda _: None)
    tuned = torch.load(tmp_path / "tuned" / "best.pt", weights_only=True)
    assert tuned["model_config"]["stem"] == 8 and list(tuned["model_config"]["encoder"]) == [12, 16, 24, 32]
    assert load_localiser(tmp_path / "tuned" / "best.pt") is not None
