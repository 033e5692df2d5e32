"""GOG on small exact scenes."""

from __future__ import annotations

import numpy as np
import pytest

from crowdtrack.errors import ConfigError
from crowdtrack.offline.gog import GOGConfig, gog_tracks
from crowdtrack.types import MotTable


def _dets(rows: list[tuple[int, float, float, float]]) -> MotTable:
    a = np.array(sorted(rows, key=lambda r: r[0]))
    return MotTable.from_points(a[:, 0].astype(np.int64), np.zeros(len(a), np.int64), a[:, 1:3], a[:, 3])


def test_two_walkers_with_a_gap_become_two_interpolated_tracks() -> None:
    rows = [(f, 10.0 + f, 50.0, 0.9) for f in range(1, 41) if not 15 <= f <= 20]  # person A, missed 15-20
    rows += [(f, 10.0 + f, 150.0, 0.9) for f in range(1, 41)]  # person B
    rows += [(f, 400.0, 400.0, 0.1) for f in range(1, 41, 3)]  # a weak false positive that flickers
    t = gog_tracks(_dets(rows))
    assert sorted(set(t.id.tolist())) == [1, 2]
    for i in (1, 2):
        mine = t.take(t.id == i)
        assert mine.frame.tolist() == list(range(1, 41))  # the gap is filled
        np.testing.assert_allclose(mine.xy[:, 0], 10.0 + mine.frame, atol=1e-9)  # linearly


def test_crossing_walkers_keep_their_identity() -> None:
    rows = [(f, 10.0 + 2 * f, 100.0 + 0.5 * f, 0.9) for f in range(1, 61)]
    rows += [(f, 130.0 - 2 * f, 100.0 - 0.5 * f, 0.9) for f in range(1, 61)]
    t = gog_tracks(_dets(rows))
    for i in sorted(set(t.id.tolist())):
        dx = np.diff(t.xy[t.id == i, 0])
        assert np.all(dx > 0) or np.all(dx < 0)  # no track turns back onto the other person


def test_nothing_confident_gives_no_track() -> None:
    assert len(gog_tracks(_dets([(f, 5.0, 5.0, 0.2) for f in range(1, 50)]))) == 0
    assert len(gog_tracks(MotTable.empty())) == 0


def test_bad_costs_are_refused() -> None:
    with pytest.raises(ConfigError, match="max_gap"):
        GOGConfig(max_gap=0)
