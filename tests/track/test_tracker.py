"""End-to-end behaviour of the tracker on small synthetic scenes."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.metrics.evaluate import evaluate_sequence
from crowdtrack.track import kalman
from crowdtrack.track.config import FORMER_NAMES, PRESETS, TrackerConfig, preset, with_overrides
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, MotTable


def _walkers(n: int, frames: int, rng: np.random.Generator) -> np.ndarray:
    """(frames, n, 2) positions of people walking straight at 0.5-1.5 px/frame, 40 px apart or more."""
    grid = np.stack(np.meshgrid(np.arange(10) * 60.0, np.arange(10) * 60.0), -1).reshape(-1, 2)[:n] + 100
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(0.5, 1.5, n)
    v = np.stack([np.cos(heading), np.sin(heading)], 1) * speed[:, None]
    return grid[None] + np.arange(frames)[:, None, None] * v[None]


def _dotted(settings: dict[str, object]) -> dict[str, object]:
    """Settings by their former flat names (as the tests' tables name them) under their dotted names."""
    return {FORMER_NAMES.get(k, k): v for k, v in settings.items()}


def _run(config: TrackerConfig, points: list[np.ndarray]) -> MotTable:
    tracker = Tracker(config)
    rows = []
    for f, pts in enumerate(points, start=1):
        out = tracker.step(FrameContext.of(f, pts))
        rows.append((np.full(len(out), f), out.id, out.xy))
    frame, ids, xy = (np.concatenate([r[k] for r in rows]) for k in range(3))
    return MotTable.from_points(frame, ids, xy.reshape(-1, 2), np.ones(len(ids)))


@pytest.mark.parametrize("name", list(PRESETS))
def test_perfect_detections_give_no_id_switch(name: str) -> None:
    rng = np.random.default_rng(0)
    truth = _walkers(50, 120, rng)
    pred = _run(preset(name), list(truth))
    gt = MotTable.from_points(np.repeat(np.arange(1, 121), 50), np.tile(np.arange(1, 51), 120),
                              truth.reshape(-1, 2), np.ones(6000))
    r = evaluate_sequence("walkers", gt, pred, 120)
    assert r.clear.IDSW == 0
    assert r.ids == 50  # one track per person, nothing spurious
    first_frame = 1 if preset(name).confirmation.first_frame else preset(name).confirmation.min_hits
    assert r.clear.TP == 50 * (120 - first_frame + 1)


def test_tracker_is_deterministic() -> None:
    rng = np.random.default_rng(3)
    truth = _walkers(40, 80, rng)
    noisy = [(p + rng.normal(0, 1.0, p.shape))[rng.random(len(p)) > 0.2] for p in truth]  # jitter, 20 % missed
    a, b = _run(preset("crowdtrack"), noisy), _run(preset("crowdtrack"), noisy)
    np.testing.assert_array_equal(a.id, b.id)
    np.testing.assert_array_equal(a.box, b.box)


def test_confirmation_needs_min_hits_and_paper_counts_all_hits() -> None:
    # A point seen in frames 1, 2, 4, 5: four hits, never more than two in a row.
    frames = [[[50.0, 50.0]], [[50.0, 50.0]], [], [[50.0, 50.0]], [[50.0, 50.0]]]
    paper = with_overrides(preset("paper"), {"confirmation.min_hits": 4})
    consecutive = with_overrides(paper, {"confirmation.consecutive_hits": True})
    assert len(_run(paper, [np.array(f).reshape(-1, 2) for f in frames])) == 1  # confirmed in frame 5
    assert len(_run(consecutive, [np.array(f).reshape(-1, 2) for f in frames])) == 0


def test_max_age_deletes_a_lost_track() -> None:
    cfg = with_overrides(preset("paper"), {"confirmation.min_hits": 1, "lifecycle.max_age": 2})
    tracker = Tracker(cfg)
    tracker.step(FrameContext.of(1, [[5.0, 5.0]]))
    for f in (2, 3, 4):
        tracker.step(FrameContext.of(f, np.zeros((0, 2))))
    assert len(tracker.mean) == 0  # unmatched 3 times > max_age 2
    out = tracker.step(FrameContext.of(5, [[5.0, 5.0]]))
    assert out.id.tolist() == [2]  # a new person, a new id


def test_reference_confirms_the_first_frame_and_writes_the_prediction() -> None:
    tracker = Tracker(preset("reference"))
    first = tracker.step(FrameContext.of(1, [[0.0, 0.0], [100.0, 0.0]]))
    assert first.id.tolist() == [1, 2]
    tracker.step(FrameContext.of(2, [[2.0, 0.0], [100.0, 0.0]]))
    third = tracker.step(FrameContext.of(3, [[4.0, 0.0], [100.0, 0.0]]))
    corrected = Tracker(with_overrides(preset("reference"), {"output.prediction": False}))
    for f, pts in enumerate([[[0.0, 0.0], [100.0, 0.0]], [[2.0, 0.0], [100.0, 0.0]], [[4.0, 0.0], [100.0, 0.0]]], 1):
        last = corrected.step(FrameContext.of(f, pts))
    assert third.xy[0, 0] < last.xy[0, 0]  # the prediction lags behind the measurement


def test_altitude_gate_follows_the_paper_formula() -> None:
    tracker = Tracker(preset("paper-alt"))
    tracker.step(FrameContext.of(1, [[0.0, 0.0]]))
    assert tracker.gate_radius(50.0).tolist() == [20.0]  # max(10, 100 / 50 * 10)
    assert tracker.gate_radius(200.0).tolist() == [10.0]
    assert Tracker(preset("paper")).gate_radius(50.0).tolist() == []


def test_bad_input_is_refused() -> None:
    tracker = Tracker()
    tracker.step(FrameContext.of(2, [[1.0, 1.0]]))
    with pytest.raises(ValueError, match="frames must increase"):
        tracker.step(FrameContext.of(2, [[1.0, 1.0]]))
    with pytest.raises(ValueError, match="NaN"):
        FrameContext.of(3, [[np.nan, 1.0]])
    with pytest.raises(ValueError, match="altitude"):
        FrameContext.of(3, [[1.0, 1.0]], altitude_m=0.0)
    with pytest.raises(ValueError, match="frame_size"):
        FrameContext.of(3, [[1.0, 1.0]], frame_size=(1920, 0))
    with pytest.raises(ConfigError, match="coast_score_decay"):
        with_overrides(TrackerConfig(), {"output.coast_score_decay": 1.5})
    with pytest.raises(ConfigError, match="preset"):
        preset("nope")
    with pytest.raises(ConfigError, match="gate.nope: not a tracker setting"):
        with_overrides(TrackerConfig(), {"gate.nope": 3})
    with pytest.raises(ConfigError, match="is a group of settings; set its members, e.g. gate.radius_px"):
        with_overrides(TrackerConfig(), gate=3)
    with pytest.raises(ConfigError, match="min_hits: not a tracker setting; did you mean confirmation.min_hits"):
        with_overrides(TrackerConfig(), {"min_hits": 3})
    with pytest.raises(ConfigError, match="lifecycle.max_age: must be a whole number, got 2.5"):
        with_overrides(TrackerConfig(), {"lifecycle.max_age": 2.5})
    with pytest.raises(ConfigError, match="gate.radius_px: must be a finite number > 0, got inf"):
        with_overrides(TrackerConfig(), {"gate.radius_px": float("inf")})
    with pytest.raises(ConfigError, match="output.coasting: cannot exceed lifecycle.max_age"):
        with_overrides(TrackerConfig(), {"output.coasting": 61})


def test_written_prediction_stays_with_its_track_after_deletions() -> None:
    # Track 1 is lost (deleted) while track 2 goes on: the prediction written for track 2 must be
    # track 2's, not that of the row that moved into its place.
    cfg = with_overrides(preset("reference"),
                         {"lifecycle.max_age": 0, "lifecycle.tentative_max_age": 0, "confirmation.first_frame": True})
    tracker = Tracker(cfg)
    tracker.step(FrameContext.of(1, [[0.0, 0.0], [100.0, 0.0]]))
    out = tracker.step(FrameContext.of(2, [[101.0, 0.0]]))
    assert out.id.tolist() == [2]
    assert abs(out.xy[0, 0] - 100.0) < 1.0  # the prediction of track 2 (at rest near 100), not of track 1 (0)


def test_adaptive_gate_follows_the_measured_jitter() -> None:
    rng = np.random.default_rng(4)
    truth = _walkers(40, 60, rng)
    cfg = with_overrides(preset("paper"), {"gate.adaptive_sigmas": 5.0, "confirmation.min_hits": 5})
    for jitter, expect_wider in ((0.3, False), (4.0, True)):
        tracker = Tracker(cfg)
        for f, p in enumerate(truth, start=1):
            tracker.step(FrameContext.of(f, p + rng.normal(0, jitter, p.shape)))
        radius = tracker.gate_radius(None)
        assert (radius.min() > cfg.gate.radius_px) == expect_wider
        if expect_wider:
            assert radius.min() == pytest.approx(5.0 * tracker.innovation_std)
            assert 4.0 < tracker.innovation_std < 8.0  # jitter of the detection plus the filter's own error


def _relink_config(**extra: object) -> TrackerConfig:
    settings: dict[str, object] = {"min_hits": 3, "max_age": 5, "tentative_max_age": 5, "relink_frames": 20,
                                   "relink_speed_px": 0.5}
    return with_overrides(preset("paper"), _dotted({**settings, **extra}))


def _lost_and_found(config: TrackerConfig, gap: int, shift: float, altitude_m: float | None = None
                    ) -> list[list[int]]:
    """A person seen in frames 1-5, missed for ``gap`` frames, seen again ``shift`` px away."""
    tracker = Tracker(config)
    ids = []
    for f in range(1, 6 + gap + 6):
        seen = f <= 5 or f > 5 + gap
        pts = [[50.0 + (shift if f > 5 else 0.0), 50.0]] if seen else []
        ids.append(tracker.step(FrameContext.of(f, pts, altitude_m=altitude_m)).id.tolist())
    return ids


def test_relink_gives_a_found_person_their_old_id() -> None:
    # Lost for 12 frames (deleted after 5), found 12 px away: within 10 + 0.5 * 13 px of the last sighting.
    ids = _lost_and_found(_relink_config(), gap=12, shift=12.0)
    assert ids[-1] == [1]
    assert _lost_and_found(_relink_config(**{"relinking.frames": 0}), gap=12, shift=12.0)[-1] == [2]  # off: a new id


def test_relink_reach_scales_with_the_altitude_aware_gate() -> None:
    # At 50 m the gate is 20 px and the walking allowance 1 px per frame: 20 + 13 = 33 px > 30 px.
    scaled = _relink_config(**{"gate.altitude": True, "relinking.gate_scaled": True})
    assert _lost_and_found(scaled, gap=12, shift=30.0, altitude_m=50.0)[-1] == [1]
    assert _lost_and_found(scaled, gap=12, shift=36.0, altitude_m=50.0)[-1] == [2]
    unscaled = _relink_config(**{"gate.altitude": True})  # 20 + 6.5 px
    assert _lost_and_found(unscaled, gap=12, shift=30.0, altitude_m=50.0)[-1] == [2]


def test_relink_refuses_what_is_too_far_or_too_late() -> None:
    assert _lost_and_found(_relink_config(), gap=12, shift=20.0)[-1] == [2]  # 20 px > 10 + 0.5 * 13
    assert _lost_and_found(_relink_config(), gap=25, shift=5.0)[-1] == [2]  # lost longer than relink_frames


def test_relink_takes_over_a_coasting_track_and_drops_it() -> None:
    # Lost for 3 frames (still coasting, max_age 5), found 11 px away: outside the 10 px gate,
    # inside the 10 + 0.5 * 4 px of the relink.
    cfg = _relink_config(**{"output.coasting": 5})
    tracker = Tracker(cfg)
    frames = [[[50.0, 50.0]]] * 5 + [[]] * 3 + [[[61.0, 50.0]]] * 4
    for f, pts in enumerate(frames, 1):
        out = tracker.step(FrameContext.of(f, pts))
    assert out.id.tolist() == [1]  # one track, the old id, not the old track coasting beside a new one
    assert len(tracker.mean) == 1
    assert tracker.next_id == 2  # one person counted


def test_relink_does_not_steal_from_a_person_still_tracked() -> None:
    # Two people 8 px apart: one is tracked throughout, the other appears later; no id is shared.
    tracker = Tracker(_relink_config())
    for f in range(1, 12):
        pts = [[50.0, 50.0]] + ([[58.0, 50.0]] if f > 4 else [])
        out = tracker.step(FrameContext.of(f, pts))
    assert sorted(out.id.tolist()) == [1, 2]


def test_relink_and_a_new_person_confirmed_in_the_same_frame() -> None:
    # Person A is lost for 3 frames and found 11 px away while person B, far off, appears at the same
    # time: A keeps id 1 (its coasting row dropped), B gets id 2, and nobody is left without an id.
    tracker = Tracker(_relink_config(**{"output.coasting": 5}))
    frames = [[[50.0, 50.0]]] * 5 + [[]] * 3 + [[[61.0, 50.0], [300.0, 300.0]]] * 4
    for f, pts in enumerate(frames, 1):
        out = tracker.step(FrameContext.of(f, pts))
    assert sorted(out.id.tolist()) == [1, 2]
    assert tracker.next_id == 3
    assert len(tracker.mean) == 2


def test_a_track_coasting_out_of_the_image_is_dropped() -> None:
    """A person walks off the right edge at 3 px per frame; the detections stop at the edge."""
    cfg = with_overrides(preset("paper"),
                         {"confirmation.min_hits": 3, "output.coasting": 60, "lifecycle.drop_outside": True})
    for size, expect_gone in (((200, 100), True), (None, False)):
        tracker = Tracker(cfg)
        for f in range(1, 80):
            x = 100.0 + 3.0 * f
            pts = [[x, 50.0]] if x < 200 else []
            out = tracker.step(FrameContext.of(f, pts, frame_size=size))
        assert (len(tracker.mean) == 0) == expect_gone  # without the image size it coasts on, out of view
        assert (len(out) == 0) == expect_gone


def _panning_crowd(scene_flow: bool) -> list[int]:
    """Thirty people standing still; the camera starts panning 3 px per frame at frame 10, while
    person 0 is missed (frames 10-25). Returns the ids shown at person 0 at the end."""
    cfg = _relink_config(**{"relinking.frames": 40, "lifecycle.scene_flow": scene_flow,
                            "lifecycle.coast_velocity_decay": 1.0})
    grid = np.stack(np.meshgrid(np.arange(6) * 60.0, np.arange(5) * 60.0), -1).reshape(-1, 2) + 200.0
    tracker = Tracker(cfg)
    for f in range(1, 36):
        shift = 3.0 * max(0, f - 9)
        pts = grid - [shift, 0.0]
        if 10 <= f <= 25:
            pts = pts[1:]
        out = tracker.step(FrameContext.of(f, pts))
    person0 = grid[0] - [3.0 * (35 - 9), 0.0]
    return out.id[np.linalg.norm(out.xy - person0, axis=1) < 5].tolist()


def test_scene_flow_carries_a_lost_person_with_the_camera() -> None:
    assert _panning_crowd(scene_flow=True) == [1]  # found where the scene took them: the old id
    assert _panning_crowd(scene_flow=False) == [31]  # left behind where they were last seen: a new id


def test_scene_flow_relaxes_a_coasting_velocity_towards_the_scene() -> None:
    cfg = with_overrides(preset("paper"),
                         {"confirmation.min_hits": 2, "lifecycle.scene_flow": True,
                          "lifecycle.coast_velocity_decay": 0.5})
    grid = np.stack(np.meshgrid(np.arange(4) * 50.0, np.arange(4) * 50.0), -1).reshape(-1, 2) + 100.0
    tracker = Tracker(cfg)
    for f in range(1, 30):  # everyone drifts 2 px per frame to the right with the camera
        tracker.step(FrameContext.of(f, grid + [2.0 * f, 0.0]))
    tracker.mean[0, 2:] = (-4.0, 3.0)  # person 0's own velocity estimate went wrong ...
    tracker.step(FrameContext.of(30, grid[1:] + [60.0, 0.0]))  # ... and they are missed
    np.testing.assert_allclose(tracker.mean[0, 2:], [(-4.0 + 2.0) / 2, 1.5], atol=0.05)  # halfway to (2, 0)


def test_a_coasting_tracks_confidence_fades() -> None:
    cfg = with_overrides(preset("paper"),
                         {"confirmation.min_hits": 2, "output.coasting": 10, "output.coast_score_decay": 0.5})
    tracker = Tracker(cfg)
    for f in (1, 2, 3):
        out = tracker.step(FrameContext.of(f, [[50.0, 50.0]], [0.8]))
    assert out.score.tolist() == [0.8]
    for f in (4, 5):
        out = tracker.step(FrameContext.of(f, []))
    assert out.score.tolist() == [0.2]  # two frames unseen: 0.8 * 0.5 ** 2


def test_the_confidence_shown_grows_with_the_evidence_gathered() -> None:
    cfg = with_overrides(preset("paper"),
                         {"confirmation.min_hits": 2, "output.coasting": 10, "output.evidence_hits": 2.0})
    tracker = Tracker(cfg)
    assert len(tracker.step(FrameContext.of(1, [[50.0, 50.0]], [0.8]))) == 0
    shown = [tracker.step(FrameContext.of(f, [[50.0, 50.0]], [0.8])).score[0] for f in (2, 3, 4, 5, 6)]
    np.testing.assert_allclose(shown, [0.8 * h / (h + 2) for h in (2, 3, 4, 5, 6)], rtol=1e-12)
    np.testing.assert_allclose(tracker.step(FrameContext.of(7, [])).score, [0.8 * 6 / 8], rtol=1e-12)  # no new evidence


def test_the_tracker_predicts_as_the_kalman_filter_does() -> None:
    tracker = Tracker(with_overrides(TrackerConfig(), {"confirmation.min_hits": 1}))
    first = np.array([[12.0, 5.0], [80.0, 39.0]])
    tracker.step(FrameContext.of(1, first))
    born_mean, born_cov = kalman.initiate(first, tracker.config.kalman)
    np.testing.assert_array_equal(tracker.mean, born_mean)  # a new track's row is kalman.initiate's state
    np.testing.assert_array_equal(tracker.cov, born_cov)
    np.testing.assert_array_equal(tracker.predicted, first)
    for f in (2, 3):
        tracker.step(FrameContext.of(f, [[10.0 + 2 * f, 5.0], [80.0, 40.0 - f]]))
    mean, cov = tracker.mean.copy(), tracker.cov.copy()
    tracker.step(FrameContext.of(4, []))
    want_mean, want_cov = kalman.predict(mean, cov, tracker.config.kalman)
    np.testing.assert_allclose(tracker.mean, want_mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tracker.cov, want_cov, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tracker.predicted, want_mean[:, :2], rtol=0, atol=1e-12)


def _contest(**extra: object) -> list[int]:
    """Unmatched frames of two tracks after a contest: A at x = 50 is seen every frame, B at x = 62
    is missed for 5 frames (its gate grows to 15 px), then one detection lies 4 px from A, 8 px from B."""
    tracker = Tracker(with_overrides(preset("paper"),
                                     {"gate.coast_growth_px": 1.0, "gate.max_radius_px": 20.0}, **_dotted(extra)))
    frames = [[[50.0, 50.0], [62.0, 50.0]]] * 5 + [[[50.0, 50.0]]] * 5 + [[[54.0, 50.0]]]
    for f, pts in enumerate(frames, 1):
        tracker.step(FrameContext.of(f, pts))
    return tracker.misses.tolist()


def test_a_grown_gate_outbids_a_fresh_track_only_under_the_papers_gain() -> None:
    assert _contest() == [1, 0]  # radius - distance: B's 15 - 8 beats A's 10 - 4
    assert _contest(gate_relative_gain=True) == [0, 6]  # 1 - 8 / 15 < 1 - 4 / 10
    assert _contest(gate_relative_gain=True, gate_gain_power=2.0) == [0, 6]


def test_squared_gains_keep_people_in_single_file_on_their_own_tracks() -> None:
    # Two people 2 px apart in single file step 3 px forward: with distances the straight pairing
    # (3 + 3) ties the crossed one (5 + 1) and the solver happens to cross them; with squared
    # distances the straight one wins (18 against 26).
    def front_to_back(**extra: object) -> list[int]:
        tracker = Tracker(with_overrides(preset("paper"), **_dotted(extra)))
        tracker.step(FrameContext.of(1, [[52.0, 50.0], [50.0, 50.0]]))  # row 0 is the one in front
        tracker.step(FrameContext.of(2, [[55.0, 50.0], [53.0, 50.0]]))
        return (-tracker.mean[:, 0]).argsort().tolist()

    assert front_to_back(gate_gain_power=2.0) == [0, 1]
    assert front_to_back() == [1, 0]  # swapped


def test_relink_reach_starts_at_a_multiple_of_the_gate() -> None:
    # 20 px after 12 frames lost: beyond 10 + 0.5 * 13 px, within 1.5 * 10 + 0.5 * 13.
    assert _lost_and_found(_relink_config(), gap=12, shift=20.0)[-1] == [2]
    assert _lost_and_found(_relink_config(**{"relinking.base_scale": 1.5}), gap=12, shift=20.0)[-1] == [1]


def test_points_outside_the_image_are_tracked_and_empty_frames_are_frames() -> None:
    # A head cut by the left border, localised 3 px outside it; an empty frame between. Unmatched
    # there, its track is outside the image, so drop_outside deletes it; found again, relinking
    # gives it back its id.
    tracker = Tracker(with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3}))
    p = [[-3.0, 50.0]]
    frames = [p, p, p, [], p, p, p]
    shown = [tracker.step(FrameContext.of(f, pts, frame_size=(100, 100))) for f, pts in enumerate(frames, 1)]
    assert [s.id.tolist() for s in shown] == [[], [], [1], [], [], [], [1]]
    assert shown[2].xy[0, 0] < 0
    kept = Tracker(with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3, "lifecycle.drop_outside": False}))
    shown = [kept.step(FrameContext.of(f, pts, frame_size=(100, 100))) for f, pts in enumerate(frames, 1)]
    assert [s.id.tolist() for s in shown] == [[], [], [1], [1], [1], [1], [1]]  # coasting through the gap


def test_confirmation_can_ask_for_a_mean_confidence() -> None:
    # A person detected at 0.8 and head-like clutter detected at 0.4, both in every frame.
    def ids(**extra: object) -> list[list[int]]:
        tracker = Tracker(with_overrides(preset("paper"), {"confirmation.min_hits": 3}, **_dotted(extra)))
        frames = [FrameContext.of(f, [[50.0, 50.0], [200.0, 50.0]], np.array([0.8, 0.4])) for f in range(1, 6)]
        return [sorted(tracker.step(frame).id.tolist()) for frame in frames]

    assert ids() == [[], [], [1, 2], [1, 2], [1, 2]]
    assert ids(confirm_min_mean_score=0.5) == [[], [], [1], [1], [1]]
    assert ids(confirm_min_mean_score=0.9) == [[]] * 5


def test_thresholds_follow_the_detectors_confidence_scale() -> None:
    # A detector scoring half as high: people at 0.4, clutter at 0.2 (one in three detections).
    people = [[50.0 + 40 * k, 50.0] for k in range(8)]
    clutter = [[50.0 + 40 * k, 300.0] for k in range(4)]
    scores = np.array([0.4] * 8 + [0.2] * 4)

    def shown(**extra: object) -> int:
        tracker = Tracker(with_overrides(preset("paper"),
                                         {"confirmation.min_hits": 3, "confirmation.min_mean_score": 0.5},
                                         **_dotted(extra)))
        for f in range(1, 6):
            out = tracker.step(FrameContext.of(f, people + clutter, scores))
        return len(out)

    assert shown() == 0  # the absolute threshold (0.5) refuses everyone
    assert shown(score_reference=0.8) == 8  # upper quartile 0.4: the threshold becomes 0.25


def test_a_duplicate_track_on_one_person_is_removed() -> None:
    # A double peak for five frames gives one person two tracks; then the single detection can
    # serve only one of them, and the other (equal in hits: the one left without) goes.
    double = [FrameContext.of(f, [[50.0, 50.0], [53.0, 50.0]]) for f in range(1, 6)]
    single = [FrameContext.of(f, [[51.5, 50.0]]) for f in range(6, 9)]

    def alive(**extra: object) -> list[int]:
        tracker = Tracker(with_overrides(preset("paper"), {"confirmation.min_hits": 3}, **_dotted(extra)))
        counts = []
        for frame in double + single:
            tracker.step(frame)
            counts.append(len(tracker.out_id))
        return counts

    assert alive() == [2] * 8
    assert alive(duplicate_radius=0.5) == [2] * 5 + [1] * 3  # within 5 px (half the 10 px gate)
    assert alive(duplicate_radius=0.1) == [2] * 8  # 1.5 px apart, beyond 1 px


def test_the_senior_of_two_duplicates_keeps_the_person() -> None:
    # Person confirmed as id 1; a second peak at 4 px starts a tentative track, which then takes
    # the person's only detection: without removal nothing is shown, with it id 1 takes the match.
    frames = [FrameContext.of(f, [[50.0, 50.0]]) for f in range(1, 6)]
    frames += [FrameContext.of(6, [[50.0, 50.0], [54.0, 50.0]]), FrameContext.of(7, [[54.0, 50.0]])]

    def last(**extra: object) -> tuple[list[int], list[list[float]]]:
        tracker = Tracker(with_overrides(preset("paper"), {"confirmation.min_hits": 3}, **_dotted(extra)))
        out = [tracker.step(frame) for frame in frames][-1]
        return out.id.tolist(), out.xy.round(1).tolist()

    assert last() == ([], [])
    ids, xy = last(duplicate_radius=0.5)
    assert ids == [1] and abs(xy[0][0] - 54.0) < 1e-9


def test_skipped_frames_are_predicted_over() -> None:
    """A live source that skips frames: the tracker steps on every third frame of fast walkers
    (6 px/frame, 18 px between the frames it sees, beyond a 10 px gate), and the motion model takes
    the larger step, so each keeps one id; without the multi-frame prediction they would be lost
    at every step."""
    config = with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3, "gate.radius_px": 10.0})
    start = np.array([[100.0, 100.0], [300.0, 200.0], [500.0, 400.0]])
    velocity = np.array([[6.0, 0.0], [0.0, 6.0], [-4.0, 4.5]])
    frames = [1, 2, *range(4, 61, 3)]  # two consecutive frames to learn the velocity, then every third
    tracker = Tracker(config)
    ids = []
    for f in frames:
        out = tracker.step(FrameContext.of(f, start + (f - 1) * velocity))
        ids.append(sorted(out.id.tolist()))
    assert ids[-1] == [1, 2, 3] and tracker.next_id == 4  # three people, three ids, no new one since
    assert not out.coasting.any()
