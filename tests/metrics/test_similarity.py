"""The same-frame pair search against brute force, on both of its cell-lookup paths."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import crowdtrack._arrays
from crowdtrack.metrics.similarity import same_frame_pairs


def _brute_force(fa: np.ndarray, xa: np.ndarray, fb: np.ndarray, xb: np.ndarray, radius: float,
                 p: float) -> list[tuple[int, int]]:
    d = np.abs(xa[:, None, :] - xb[None, :, :])
    dist = d.max(axis=2) if p == np.inf else np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    hit = (fa[:, None] == fb[None, :]) & (dist <= radius)
    return [(int(i), int(j)) for i, j in zip(*np.nonzero(hit), strict=True)]


@st.composite
def point_sets(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    def side() -> tuple[np.ndarray, np.ndarray]:
        n = draw(st.integers(0, 30))
        frames = draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))
        coords = st.floats(-200, 2000, allow_nan=False, allow_infinity=False)
        xy = draw(st.lists(st.tuples(coords, coords), min_size=n, max_size=n))
        return np.array(frames, dtype=np.int64), np.array(xy, dtype=float).reshape(-1, 2)

    fa, xa = side()
    fb, xb = side()
    return fa, xa, fb, xb, draw(st.sampled_from([1.0, 20.0, 26.0, 300.0]))


@pytest.mark.parametrize("table", [True, False], ids=["cell table", "sorted search"])
@settings(max_examples=150, deadline=None)
@given(sets=point_sets(), p=st.sampled_from([2.0, np.inf]))
def test_same_frame_pairs_equal_brute_force(table: bool, sets, p: float) -> None:  # noqa: ANN001
    fa, xa, fb, xb, radius = sets
    saved = crowdtrack._arrays.DENSE_KEYS
    crowdtrack._arrays.DENSE_KEYS = saved if table else -1
    try:
        i, j = same_frame_pairs(fa, xa, fb, xb, radius=radius, p=p)
    finally:
        crowdtrack._arrays.DENSE_KEYS = saved
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == _brute_force(fa, xa, fb, xb, radius, p)
