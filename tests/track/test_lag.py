"""The bounded-lag output: written late, settled by what came after."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError
from crowdtrack.track.config import preset, with_overrides
from crowdtrack.track.lag import LaggedOutput, lag_frames
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, TrackedPoints


def _run(config, frames: list[list[list[float]]], lag: int) -> list[TrackedPoints]:  # noqa: ANN001
    lagged = LaggedOutput(Tracker(config), lag)
    out = [s for f, pts in enumerate(frames, start=1) for s in lagged.step(FrameContext.of(f, pts))[1]]
    return out + lagged.flush()


PAPER3 = with_overrides(preset("paper"), {"confirmation.min_hits": 3, "lifecycle.max_age": 4,
                                          "lifecycle.tentative_max_age": 4})


def test_a_confirmed_track_is_written_back_from_its_first_detection() -> None:
    walk = [[[10.0 + 2 * f, 50.0]] for f in range(1, 11)]
    online = _run(PAPER3, walk, lag=0)
    lagged = _run(PAPER3, walk, lag=4)
    assert [len(s) for s in online] == [0, 0] + [1] * 8  # confirmed at its third match
    assert [len(s) for s in lagged] == [1] * 10  # with hindsight, from the first
    assert [s.frame for s in lagged] == list(range(1, 11))
    np.testing.assert_allclose(lagged[0].xy, [[12.0, 50.0]])  # at its detection
    assert all(s.id.tolist() == [1] for s in lagged)


def test_a_confirmation_beyond_the_lag_is_not_written_back() -> None:
    walk = [[[10.0 + 2 * f, 50.0]] for f in range(1, 11)]
    lagged = _run(PAPER3, walk, lag=1)  # frame 1 is written before the track confirms at frame 3
    assert [len(s) for s in lagged] == [0, 1] + [1] * 8


def test_a_track_that_never_confirms_is_never_written() -> None:
    blips = [[[100.0, 100.0]], [[100.0, 100.0]], [], [], [], [], [], [], [], []]
    assert all(len(s) == 0 for s in _run(PAPER3, blips, lag=5))


def test_a_gap_found_again_is_filled_between_the_matches_and_one_never_found_is_dropped() -> None:
    config = with_overrides(preset("paper"), {"confirmation.min_hits": 3, "output.coasting": 10,
                                               "lifecycle.max_age": 10})
    seen = [f for f in range(1, 21) if not 8 <= f <= 11]  # missed in frames 8-11, then seen again
    truth = {f: 10.0 + 3.0 * f for f in range(1, 21)}
    walk = [[[truth[f], 50.0]] if f in seen else [] for f in range(1, 21)]
    lagged = _run(config, walk, lag=6)
    gap = {s.frame: s for s in lagged if 8 <= s.frame <= 11}
    assert all(len(s) == 1 and s.coasting.all() for s in gap.values())
    assert max(abs(float(s.xy[0, 0]) - truth[f]) for f, s in gap.items()) < 1.0  # on the person's line
    # lost for good: the coasting positions after the last detection are not written
    lost = _run(config, walk[:7] + [[]] * 17, lag=20)
    assert {s.frame for s in lost if len(s)} == set(range(1, 8))
    # while undecided (still coasting when the frame is written) it is shown as the tracker shows it
    short_lag = _run(config, walk[:7] + [[]] * 17, lag=2)
    assert {s.frame for s in short_lag if len(s)} >= set(range(1, 11))


def test_two_people_with_crossing_gaps_keep_their_ids() -> None:
    config = with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 3, "confirmation.min_mean_score": 0.0,
                                                   "scores.reference": 0.0, "scores.low_score": 0.0})
    frames = []
    for f in range(1, 31):
        pts = [[50.0 + 2 * f, 50.0]] if not 10 <= f <= 13 else []
        pts.append([300.0 - 2 * f, 200.0])
        frames.append(pts)
    lagged = _run(config, frames, lag=8)
    by_id: dict[int, list[float]] = {}
    for s in lagged:
        for i, (x, _) in zip(s.id.tolist(), s.xy.tolist(), strict=True):
            by_id.setdefault(i, []).append(x)
    assert len(by_id) == 2 and all(len(v) == 30 for v in by_id.values())


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 12))
def test_every_frame_is_written_once_in_order_with_the_online_ids(seed: int, lag: int) -> None:
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 300, (8, 2))
    frames = [(start + f * rng.normal(0, 0.3, (8, 2)))[rng.random(8) < 0.8].tolist() for f in range(1, 41)]
    config = with_overrides(preset("crowdtrack"), {"confirmation.min_hits": 4})
    online = _run(config, frames, lag=0)
    lagged = _run(config, frames, lag=lag)
    assert [s.frame for s in lagged] == list(range(1, 41))
    assert {i for s in lagged for i in s.id.tolist()} == {i for s in online for i in s.id.tolist()}
    assert all(len(set(s.id.tolist())) == len(s) for s in lagged)  # one row per id and frame


def test_memory_is_bounded_by_the_lag() -> None:
    lagged = LaggedOutput(Tracker(PAPER3), lag=7)
    for f in range(1, 60):
        lagged.step(FrameContext.of(f, [[10.0 + f, 50.0], [90.0, 20.0 + f]]))
        assert len(lagged._rows) <= 7


def test_lag_zero_is_the_tracker_itself() -> None:
    walk = [[[10.0 + 2 * f, 50.0]] for f in range(1, 11)]
    tracker = Tracker(PAPER3)
    direct = [tracker.step(FrameContext.of(f, pts)) for f, pts in enumerate(walk, start=1)]
    for a, b in zip(_run(PAPER3, walk, lag=0), direct, strict=True):
        assert a.frame == b.frame and a.id.tolist() == b.id.tolist() and np.array_equal(a.xy, b.xy)


def test_the_lag_in_seconds_is_checked() -> None:
    assert lag_frames(2.0, 25.0) == 50
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="--lag"):
            lag_frames(bad, 25.0)
    with pytest.raises(ConfigError, match="lag"):
        LaggedOutput(Tracker(PAPER3), lag=-1)
