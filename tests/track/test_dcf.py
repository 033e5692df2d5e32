"""Deep discriminative correlation filters: the batched bank, and the tracker carrying a missed person."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.metrics.evaluate import evaluate_sequence
from crowdtrack.track.config import TrackerConfig, with_overrides
from crowdtrack.track.dcf import AUTHORS_DCF, DcfConfig, FilterBank, patch_side
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, MotTable

C = 16


def _feature_map(centres: np.ndarray, signature: np.ndarray, h: int, w: int, rng: np.random.Generator
                 ) -> np.ndarray:
    """(16, h, w) map: a blob per object (centres in feature px), each channel its own width and
    amplitude (the object's signature), plus noise, rectified like a ReLU's output."""
    out = rng.normal(0.0, 0.02, (C, h, w)).astype(np.float32)
    for (cx, cy), (sigma, amp) in zip(centres, signature, strict=True):  # test scene: a handful of objects
        x0, y0 = int(cx) - 10, int(cy) - 10
        ys, xs = np.mgrid[max(0, y0):min(h, y0 + 21), max(0, x0):min(w, x0 + 21)] + 0.5
        blob = np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2)[None] / (2 * sigma[:, None, None] ** 2))
        out[:, max(0, y0):min(h, y0 + 21), max(0, x0):min(w, x0 + 21)] += amp[:, None, None] * blob
    return np.maximum(out, 0.0)


def _signatures(n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.uniform(1.0, 3.0, C), rng.uniform(0.2, 1.0, C)) for _ in range(n)]


def test_patch_side_follows_ecos_image_sample() -> None:
    assert patch_side(10.0, 0.5) == 24 and patch_side(20.0, 0.5) == 40  # the spec's table (P for 544-row maps)
    assert patch_side(10.0, 544 / 1080) == 24 and patch_side(20.0, 544 / 2160) == 20


def test_the_bank_follows_moving_objects_without_any_detection() -> None:
    rng = np.random.default_rng(0)
    h, w, n = 200, 320, 12
    pos = np.column_stack([np.linspace(50, 270, n), rng.uniform(60, 140, n)])  # spread: no crossings, off the border
    velocity = rng.uniform(-0.6, 0.6, (n, 2))
    signature = _signatures(n, rng)
    bank = FilterBank(DcfConfig())
    bank.create(np.arange(n), _feature_map(pos, signature, h, w, rng), pos * 2.0, 10.0, 0.5)
    for _ in range(30):
        pos = pos + velocity
        est, psr = bank.step(_feature_map(pos, signature, h, w, rng), 0.5)
    error = np.hypot(*(est / 2.0 - pos).T)
    assert np.median(error) < 0.3 and error.max() < 1.0  # feature px, after about 20 px of motion
    assert np.median(psr) > 10


def test_an_unreliable_response_gives_no_estimate() -> None:
    rng = np.random.default_rng(1)
    pos = np.array([[60.0, 50.0]])
    bank = FilterBank(DcfConfig(min_psr=8.0))
    bank.create(np.array([7]), _feature_map(pos, _signatures(1, rng), 100, 120, rng), pos * 2.0, 10.0, 0.5)
    est, psr = bank.step(rng.normal(0, 0.02, (C, 100, 120)).clip(0).astype(np.float32), 0.5)  # the object gone
    assert np.isnan(est).all() and psr[0] < 8.0


def test_bad_filter_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match="learning_rate"):
        DcfConfig(learning_rate=0.0)


def _scene(ddcf: bool, gap: range, dcf: DcfConfig | None = None) -> tuple[MotTable, MotTable]:
    """Two people, one walking a quarter circle and not detected in ``gap``; tracks and truth."""
    rng = np.random.default_rng(3)
    frames = 80
    t = np.arange(frames)
    angle = np.clip((t - 20) / 40.0, 0.0, 1.0) * np.pi / 2  # turns left between frames 20 and 60
    step = np.column_stack([np.cos(angle), -np.sin(angle)]) * 1.5
    a = np.array([100.0, 300.0]) + np.cumsum(step, axis=0)
    b = np.column_stack([np.full(frames, 380.0), 100.0 + 0.8 * t])
    signature = _signatures(2, rng)
    tracker = Tracker(with_overrides(TrackerConfig(ddcf=ddcf, dcf=dcf or DcfConfig()), {"confirmation.min_hits": 5}))
    rows = []
    for f in range(frames):
        people = np.stack([a[f], b[f]])
        seen = people[1:] if f + 1 in gap else people
        ctx = FrameContext.of(f + 1, seen + rng.normal(0, 0.3, seen.shape), features=_feature_map(
            people / 2.0, signature, 240, 320, rng), frame_size=(640, 480))
        out = tracker.step(ctx)
        rows += [(f + 1, i, x, y) for i, (x, y) in zip(out.id.tolist(), out.xy.tolist(), strict=True)]
    got = np.array(rows)
    tracks = MotTable.from_points(got[:, 0].astype(int), got[:, 1].astype(int), got[:, 2:4], np.ones(len(got)))
    truth = MotTable.from_points(np.repeat(np.arange(1, frames + 1), 2), np.tile([1, 2], frames),
                                 np.stack([a, b], axis=1).reshape(-1, 2), np.ones(2 * frames))
    return tracks, truth


def test_the_filter_carries_a_missed_person_through_twenty_frames() -> None:
    gap = range(31, 51)  # frames 31-50: person 1 not detected while turning
    tracks, truth = _scene(True, gap)
    result = evaluate_sequence("s", truth, tracks, 80)
    assert result.clear.IDSW == 0 and len(np.unique(tracks.id)) == 2
    in_gap = np.isin(tracks.frame, list(gap))
    carried = tracks.take(in_gap & (tracks.id == tracks.id[tracks.frame == 10][0]))
    assert len(carried) == len(gap)  # shown all along, at the filter's estimate
    want = truth.take(np.isin(truth.frame, list(gap)) & (truth.id == 1))
    assert np.hypot(*(carried.xy - want.xy).T).max() < 2.0
    without, _ = _scene(False, gap)  # the Kalman filter alone goes straight on and loses them
    assert len(np.unique(without.id)) == 3


def test_the_authors_filters_carry_the_person_as_well() -> None:
    # Learnt at the prediction, 10 channels, leftovers within one diameter, no frame limit.
    gap = range(31, 51)
    tracks, truth = _scene(True, gap, AUTHORS_DCF)
    assert evaluate_sequence("s", truth, tracks, 80).clear.IDSW == 0 and len(np.unique(tracks.id)) == 2
    assert np.isin(list(gap), tracks.frame[tracks.id == tracks.id[tracks.frame == 10][0]]).all()


def test_a_track_is_carried_for_at_most_max_frames_since_its_last_detection() -> None:
    # A new filter would start its own count again: the track's count since its last detection holds.
    gap = range(31, 51)
    tracks, _ = _scene(True, gap, DcfConfig(max_frames=5))
    person = tracks.id[tracks.frame == 10][0]
    shown = tracks.frame[(tracks.id == person) & np.isin(tracks.frame, list(gap))]
    assert shown.tolist() == [31, 32, 33, 34, 35]


def test_the_filters_need_features_and_the_frame_size() -> None:
    tracker = Tracker(with_overrides(TrackerConfig(ddcf=True), {"confirmation.min_hits": 2}))
    with pytest.raises(ValueError, match="features"):
        tracker.step(FrameContext.of(1, [[5.0, 5.0]]))
    tracker.reset()
    features = np.zeros((C, 20, 20), np.float32)
    tracker.step(FrameContext.of(1, [[5.0, 5.0]], features=features))
    with pytest.raises(ValueError, match="frame size"):
        tracker.step(FrameContext.of(2, [[5.0, 5.0]], features=features))
