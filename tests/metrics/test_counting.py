"""Count metrics: people in view per frame, and the unique count's breakdown into causes."""

from __future__ import annotations

from fractions import Fraction
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError
from crowdtrack.io.sequences import list_gt_sequences, read_gt_sequence
from crowdtrack.metrics.counting import CountBreakdown, explain_counts, frame_counts
from crowdtrack.metrics.evaluate import EvalConfig, combine, evaluate_sequence
from crowdtrack.sim.perturb import PerturbConfig, perturb_tracks
from crowdtrack.types import MotTable
from tests.metrics.test_exact import table
from tests.metrics.test_reference import scenes

populated = scenes().filter(lambda scene: len(scene[0]) > 0)


def track(tid: int, frames: range, x: float, y: float = 50.0, dx: float = 0.0) -> list[tuple[int, int, float, float]]:
    """Rows of one id over the frames, at (x + dx * step, y)."""
    return [(f, tid, x + dx * i, y) for i, f in enumerate(frames)]


def join(*tables: MotTable) -> MotTable:
    both = MotTable(*(np.concatenate([getattr(t, f) for t in tables]) for f in ("frame", "id", "box", "conf")))
    return both.take(np.argsort(both.frame, kind="stable"))


# -- per-frame counts ----------------------------------------------------------------------------------------------


def test_frame_counts_by_hand() -> None:
    # Frames 1..4: gt 2, 1, 0, 3 (frame 4 has a zero-marked row, ignored); pred 1, 3, 2, 3.
    # |e| = 1, 2, 2, 0 -> MAE 5/4; relative 1/2, 2/1, 2/max(0, 1), 0 -> nMAE (1/2 + 2 + 2) / 4 = 9/8;
    # signed -1, +2, +2, 0 -> bias 3/4.
    gt = join(table([(1, 1, 0, 0), (1, 2, 50, 0), (2, 1, 0, 0), (4, 1, 0, 0), (4, 2, 50, 0), (4, 3, 90, 0)]),
              table([(4, 9, 200, 0)], conf=0.0))
    pred = table([(1, 5, 0, 0), (2, 5, 0, 0), (2, 6, 9, 0), (2, 7, 99, 0), (3, 5, 0, 0), (3, 6, 9, 0),
                  (4, 5, 0, 0), (4, 6, 50, 0), (4, 8, 90, 0)])
    c = frame_counts(gt, pred, 4)
    assert c.gt.tolist() == [2, 1, 0, 3] and c.pred.tolist() == [1, 3, 2, 3]
    assert (c.mae, c.nmae, c.bias) == (float(Fraction(5, 4)), float(Fraction(9, 8)), float(Fraction(3, 4)))


def test_frame_counts_refuse_rows_beyond_the_sequence() -> None:
    with pytest.raises(ValueError, match="outside frames 1..2"):
        frame_counts(table([(1, 1, 0, 0)]), table([(3, 1, 0, 0)]), 2)


def test_pooled_and_per_sequence_means_differ_by_weighting() -> None:
    # Sequence a: 2 frames, one person, predicted in frame 1 only: |e| = 0, 1 -> MAE 1/2, nMAE 1/2.
    # Sequence b: 4 frames, perfect: MAE 0. Pooled over 6 frames: 1/6; mean of sequences: 1/4.
    # Unique count: a has 1 id for 1 person, b too: Tr-bias 0. The bias: a -1/2, pooled -1/6.
    one = table(track(1, range(1, 3), 50))
    a = evaluate_sequence("a", one, table([(1, 4, 50, 50)]), 2)
    four = table(track(1, range(1, 5), 50))
    b = evaluate_sequence("b", four, four, 4)
    s = combine([a, b]).summary()
    assert s["Count-MAE"] == pytest.approx(1 / 6, abs=1e-15) and s["Count-MAE-seq"] == pytest.approx(1 / 4, abs=1e-15)
    assert s["Count-nMAE"] == pytest.approx(1 / 6, abs=1e-15) and s["Count-nMAE-seq"] == pytest.approx(1 / 4)
    assert s["Count-bias"] == pytest.approx(-1 / 6, abs=1e-15) and s["Count-bias-seq"] == pytest.approx(-1 / 4)
    assert s["Count-frames"] == 6 and s["Tr-bias"] == 0.0


def test_signed_unique_count_error_tells_over_from_under_counting() -> None:
    # a: 2 people, 3 ids (+1, +1/2); b: 2 people, 1 id (-1, -1/2): Tr-MAE 1 but Tr-bias 0.
    gt = table(track(1, range(1, 4), 50) + track(2, range(1, 4), 300))
    over = table(track(1, range(1, 4), 50) + track(2, range(1, 3), 300) + [(3, 3, 300, 50)])
    under = table(track(1, range(1, 4), 50))
    s = combine([evaluate_sequence("a", gt, over, 3), evaluate_sequence("b", gt, under, 3)]).summary()
    assert (s["Tr-MAE"], s["Tr-bias"], s["Tr-nbias"]) == (1.0, 0.0, 0.0)
    s = combine([evaluate_sequence("a", gt, over, 3)]).summary()
    assert (s["Tr-bias"], s["Tr-nbias"]) == (1.0, 0.5)


@settings(max_examples=60, deadline=None)
@given(populated)
def test_perfect_predictions_have_no_count_error(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, _, n = scene
    kept = gt.annotated()
    r = evaluate_sequence("s", gt, kept, n)
    assert not r.counts.error.any() and (r.counts.mae, r.counts.nmae, r.counts.bias) == (0.0, 0.0, 0.0)
    s = combine([r]).summary()
    assert s["Count-MAE"] == s["Count-nMAE"] == s["Count-bias"] == s["Tr-bias"] == 0.0


@settings(max_examples=60, deadline=None)
@given(populated, st.data())
def test_a_false_detection_raises_its_frame_error_by_at_most_one(scene: tuple[MotTable, MotTable, int],
                                                                 data: st.DataObject) -> None:
    gt, pred, n = scene
    f = data.draw(st.integers(1, n))
    x, y = data.draw(st.integers(0, 60)), data.draw(st.integers(0, 60))
    fake = MotTable.from_points(np.array([f]), np.array([999]), np.array([[x, y]], dtype=float), np.ones(1))
    before, after = frame_counts(gt, pred, n), frame_counts(gt, join(pred, fake), n)
    change = np.abs(after.error) - np.abs(before.error)
    assert change[f - 1] <= 1 and abs(change[f - 1]) == 1
    assert not np.delete(change, f - 1).any()
    assert after.relative_error[f - 1] - before.relative_error[f - 1] <= 1.0 / max(before.gt[f - 1], 1) + 1e-15


def relabel(pred: MotTable, rnd) -> MotTable:  # noqa: ANN001
    ids = np.unique(pred.id)
    new = np.array(rnd.sample(range(1, 10_000), len(ids)), dtype=np.int64)
    return MotTable(pred.frame, new[np.searchsorted(ids, pred.id)], pred.box, pred.conf)


@settings(max_examples=60, deadline=None)
@given(populated, st.randoms(use_true_random=False))
def test_relabelling_ids_changes_no_count_metric(scene: tuple[MotTable, MotTable, int], rnd) -> None:  # noqa: ANN001
    gt, pred, n = scene
    a, b = evaluate_sequence("s", gt, pred, n), evaluate_sequence("s", gt, relabel(pred, rnd), n)
    assert np.array_equal(a.counts.error, b.counts.error)
    assert a.breakdown == b.breakdown
    relabelled_gt = relabel(gt, rnd)
    assert evaluate_sequence("s", relabelled_gt, pred, n).breakdown == a.breakdown


# -- the breakdown: exact scenes -----------------------------------------------------------------------------------

# Every person walks 1 px per frame along y = 50 + 100 * lane, lanes far apart (no box overlap).
def lane(tid: int, frames: range, k: int, dx: float = 1.0) -> list[tuple[int, int, float, float]]:
    return [(f, tid, 100.0 + dx * (f - 1), 50.0 + 100.0 * k) for f in frames]


def counts_of(b: CountBreakdown) -> dict[str, int]:
    return {k: v for k, v in b.as_dict().items() if v and k not in ("gt_ids", "ids", "error")}


CASES = [
    # person 1 tracked whole by id 1; id 9 sits alone far away: a false track.
    pytest.param(lane(1, range(1, 41), 0), lane(1, range(1, 41), 0) + lane(9, range(5, 25), 5),
                 {"counted": 1, "false_tracks": 1}, id="false-track"),
    # person 1 tracked by id 1, and id 2 sits 3 px beside it in frames 10..40: two ids on one person.
    pytest.param(lane(1, range(1, 41), 0),
                 lane(1, range(1, 41), 0) + [(f, 2, x + 3.0, y) for f, _, x, y in lane(1, range(10, 41), 0)],
                 {"counted": 1, "duplicates": 1}, id="duplicate"),
    # person 1's frames split: id 1 in frames 1..20, id 2 in frames 21..40 (in sequence).
    pytest.param(lane(1, range(1, 41), 0), lane(1, range(1, 21), 0) + lane(2, range(21, 41), 0, dx=1.0),
                 {"counted": 1, "fragments": 1}, id="fragment"),
    # as above, but id 2 takes over at frame 31 and lives on 10 frames on nobody: 10 own rows and
    # 10 alone, a tie, which goes to own: still a fragment.
    pytest.param(lane(1, range(1, 41), 0),
                 lane(1, range(1, 31), 0) + lane(2, range(31, 41), 0) + [(f, 2, 900.0, 900.0) for f in range(41, 51)],
                 {"counted": 1, "fragments": 1}, id="fragment-tie"),
    # person 2 is in view 10 frames (< 25) and nobody tracks them.
    pytest.param(lane(1, range(1, 41), 0) + lane(2, range(15, 25), 2), lane(1, range(1, 41), 0),
                 {"counted": 1, "brief": 1}, id="brief"),
    # person 2 is in view 40 frames and nobody tracks them.
    pytest.param(lane(1, range(1, 41), 0) + lane(2, range(1, 41), 2), lane(1, range(1, 41), 0),
                 {"counted": 1, "missed": 1}, id="missed"),
    # id 1 follows person 1 (frames 1..30), then carries on with person 2 (frames 31..60, another
    # lane): one id for two people. Both pairs have 30 frames; the earlier one counts person 1.
    pytest.param(lane(1, range(1, 31), 0) + lane(2, range(31, 61), 3),
                 lane(1, range(1, 31), 0) + [(f, 1, x, y) for f, _, x, y in lane(2, range(31, 61), 3)],
                 {"counted": 1, "merged": 1}, id="merged"),
]


@pytest.mark.parametrize(("gt_rows", "pred_rows", "expected"), CASES)
def test_each_cause_alone(gt_rows: list, pred_rows: list, expected: dict[str, int]) -> None:
    b = explain_counts(table(gt_rows), table(pred_rows), 60)
    assert counts_of(b) == expected


def test_every_cause_in_one_scene() -> None:
    # People: 1 tracked (id 1); 2 fragmented (ids 2, 3); 3 with a duplicate (ids 4, 5); 4 brief
    # (10 frames) and 5 missed (40 frames), untracked; id 9 a false track.
    # IDs 6 = counted 3 + fragments 1 + duplicates 1 + false 1; GT_IDs 5 = counted 3 + brief 1 + missed 1.
    gt = table(lane(1, range(1, 41), 0) + lane(2, range(1, 41), 1) + lane(3, range(1, 41), 2)
               + lane(4, range(5, 15), 3) + lane(5, range(1, 41), 4))
    pred = table(lane(1, range(1, 41), 0) + lane(2, range(1, 18), 1) + lane(3, range(18, 41), 1)
                 + lane(4, range(1, 41), 2) + [(f, 5, x - 4.0, y) for f, _, x, y in lane(3, range(3, 41), 2)]
                 + lane(9, range(1, 41), 8))
    b = explain_counts(gt, pred, 40)
    assert b == CountBreakdown(gt_ids=5, ids=6, counted=3, fragments=1, duplicates=1, false_tracks=1, merged=0,
                               brief=1, missed=1)
    assert b.error == 1 == b.excess - b.shortfall


def test_a_false_track_crossing_a_person_stays_a_false_track() -> None:
    # Person 1 tracked by id 1, except frames 20..22 where id 1 is absent and id 9, a 22-frame false
    # track moving 6 px a frame across the person's path, passes over the person: CLEAR matches it
    # there (3 frames). 2 * 3 < min(22, 50), so id 9 counts no one; its rows are 3 own and 19 alone
    # (more than 10 px from the person): a false track, not a fragment of person 1.
    # (Had id 9 lived on, CLEAR's continuation at THRESHOLD 0 would have kept it on the person.)
    person = lane(1, range(1, 51), 0)
    own = [r for r in person if not 20 <= r[0] <= 22]
    crossing = [(f, 9, 100.0 + (f - 1), 50.0 + 6.0 * (f - 21)) for f in range(1, 23)]
    gt, pred = table(person), table(own + crossing)
    b = explain_counts(gt, pred, 50)
    assert counts_of(b) == {"counted": 1, "false_tracks": 1}


def test_a_false_track_crossing_an_untracked_person_counts_no_one() -> None:
    # As above, but nobody tracks person 2: CLEAR matches id 9 to them in frames 20..22 only.
    # 2 * 3 < min(22, 50): id 9 counts no one (a false track), and person 2, matched in 3 of 50
    # frames (less than half), was missed.
    crossing = [(f, 9, 100.0 + (f - 1), 250.0 + 6.0 * (f - 21)) for f in range(1, 23)]
    gt = table(lane(1, range(1, 51), 0) + lane(2, range(1, 51), 2))
    b = explain_counts(gt, table(lane(1, range(1, 51), 0) + crossing), 50)
    assert counts_of(b) == {"counted": 1, "false_tracks": 1, "missed": 1}


def test_a_track_that_outlives_its_person_still_counts_them() -> None:
    # Id 1 follows person 1 in all 30 of their frames, then lives on for 70 frames on nobody:
    # 2 * 30 >= min(100, 30), so it counts person 1 (the id is not an extra one).
    tail = [(f, 1, 900.0, 900.0) for f in range(31, 101)]
    b = explain_counts(table(lane(1, range(1, 31), 0)), table(lane(1, range(1, 31), 0) + tail), 100)
    assert counts_of(b) == {"counted": 1}


def test_equal_pairs_go_to_the_earlier_one() -> None:
    # Person 1 (frames 1..40): id 1 on frames 1..20, id 2 on frames 21..40 and then 21 frames on
    # nobody. Both pairs have 20 frames and are eligible (2 * 20 >= min(41, 40)); id 1's starts
    # first and counts the person. Id 2's rows: 20 own, 21 alone: a false track.
    rows = lane(1, range(1, 21), 0) + lane(2, range(21, 41), 0) + [(f, 2, 900.0, 900.0) for f in range(41, 62)]
    b = explain_counts(table(lane(1, range(1, 41), 0)), table(rows), 61)
    assert counts_of(b) == {"counted": 1, "false_tracks": 1}


def test_brief_threshold_is_a_parameter() -> None:
    gt = table(lane(1, range(1, 41), 0) + lane(2, range(15, 25), 2))
    pred = table(lane(1, range(1, 41), 0))
    assert counts_of(explain_counts(gt, pred, 40, brief_frames=10)) == {"counted": 1, "missed": 1}
    with pytest.raises(ConfigError, match="brief_frames"):
        EvalConfig(brief_frames=0)


def test_no_predictions_leave_everyone_uncounted() -> None:
    gt = table(lane(1, range(1, 41), 0) + lane(2, range(15, 25), 2))
    b = evaluate_sequence("s", gt, MotTable.empty(), 40).breakdown
    assert counts_of(b) == {"brief": 1, "missed": 1} and b.ids == 0


# -- the breakdown: identities on random scenes ----------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(populated, st.integers(1, 8), st.floats(1.0, 15.0))
def test_the_parts_add_up(scene: tuple[MotTable, MotTable, int], brief: int, radius: float) -> None:
    gt, pred, n = scene
    b = explain_counts(gt, pred, n, brief_frames=brief, duplicate_radius_px=radius)
    assert b.ids == len(np.unique(pred.id)) and b.gt_ids == len(np.unique(gt.annotated().id))
    assert b.ids == b.counted + b.fragments + b.duplicates + b.false_tracks
    assert b.gt_ids == b.counted + b.merged + b.brief + b.missed
    assert min(b.as_tuple()) >= 0


@settings(max_examples=60, deadline=None)
@given(populated)
def test_ground_truth_against_itself_counts_everyone(scene: tuple[MotTable, MotTable, int]) -> None:
    gt, _, n = scene
    b = evaluate_sequence("s", gt, gt.annotated(), n).breakdown
    assert b.counted == b.gt_ids == b.ids


@settings(max_examples=60, deadline=None)
@given(populated, populated)
def test_pooled_breakdown_is_the_sum(a: tuple[MotTable, MotTable, int], b: tuple[MotTable, MotTable, int]) -> None:
    ra, rb = evaluate_sequence("a", *a), evaluate_sequence("b", *b)
    pooled = combine([ra, rb]).breakdown()
    assert pooled.as_tuple() == tuple(x + y for x, y in zip(ra.breakdown.as_tuple(), rb.breakdown.as_tuple(),
                                                           strict=True))


# -- cross-check on predictions derived from real ground truth -------------------------------------------------------


def injected(gt: MotTable, pred: MotTable, config: PerturbConfig) -> tuple[int, int]:
    """(false tracks, fragments) that ``perturb_tracks`` put in: its false tracks take the last ids."""
    n_gt = len(np.unique(gt.annotated().id))
    n_false = int(round(config.false_track_ratio * n_gt))
    return n_false, len(np.unique(pred.id)) - n_false - n_gt


def perturbed_breakdowns(root: Path, names: list[str], config: PerturbConfig) -> tuple[CountBreakdown, int, int]:
    total, n_false, n_frag = CountBreakdown.zero(), 0, 0
    for seed, name in enumerate(names):
        seq = read_gt_sequence(root, name)
        pred = perturb_tracks(seq.table, seq.info.length, config, np.random.default_rng(seed))
        f, g = injected(seq.table, pred, config)
        n_false, n_frag = n_false + f, n_frag + g
        total = total + explain_counts(seq.table, pred, seq.info.length)
    return total, n_false, n_frag


@pytest.mark.parametrize("config", [PerturbConfig(miss_rate=0.0, swap_rate=0.0), PerturbConfig()],
                         ids=["fragments-and-false-tracks-only", "perturb-defaults"])
def test_sample_recovers_the_perturbation_exactly(config: PerturbConfig) -> None:
    # The built-in sample (one DroneCrowd, one UP-COUNT-TRACK sequence) is sparse enough that every
    # injected false track stays away from tracked people and every fragment keeps a row.
    with resources.as_file(resources.files("crowdtrack") / "data" / "sample") as root:
        total, n_false, n_frag = perturbed_breakdowns(root, list_gt_sequences(root), config)
    assert (total.false_tracks, total.fragments, total.counted) == (n_false, n_frag, total.gt_ids)
    assert total.duplicates == total.merged == total.brief == total.missed == 0


def test_dronecrowd_recovers_the_perturbation_closely(shared_gt: Path) -> None:
    # In DroneCrowd's crowds a false track (a random walk) can spend most of its life within 10 px
    # of a tracked person, and is then a duplicate; swaps and misses move a few more ids.
    root = shared_gt / "dronecrowd"
    total, n_false, n_frag = perturbed_breakdowns(root, list_gt_sequences(root)[:8], PerturbConfig())
    assert abs(total.false_tracks - n_false) <= 0.1 * n_false
    assert abs(total.fragments - n_frag) <= 0.02 * n_frag
    assert total.duplicates <= 0.01 * total.ids and total.counted >= 0.99 * total.gt_ids
