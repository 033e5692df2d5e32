"""The chain of stage threads: order kept, errors raised where the frames are consumed, bounded
queues, stopping; latency percentiles."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdtrack.jobs._pipeline import Chain, Latency, Stage


def _jittered(seed: int):
    """Work that takes a varying few milliseconds, so that workers finish out of order."""
    rng = np.random.default_rng(seed)
    delays = rng.uniform(0.0, 0.004, 1000)

    def work(item: object) -> object:
        time.sleep(delays[int(item) % len(delays)])  # type: ignore[call-overload]
        return int(item) * 10  # type: ignore[call-overload]

    return work


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_items_come_out_in_order_whatever_the_workers(workers: int) -> None:
    chain = Chain(range(60), [Stage("a", _jittered(0), workers=workers), Stage("b", lambda x: x + 1, workers=2)])
    try:
        assert list(chain) == [10 * i + 1 for i in range(60)]
    finally:
        chain.close()
    assert chain.clock.frames["a"] == 60 and chain.clock.frames["decode"] == 61  # the end is read too


def test_a_stage_error_is_raised_where_the_items_are_taken_after_the_items_before_it() -> None:
    def fail_at_7(x: object) -> object:
        if x == 7:
            raise ValueError("frame 7 is bad")
        return x

    chain = Chain(range(20), [Stage("a", fail_at_7, workers=2)])
    got = []
    with pytest.raises(ValueError, match="frame 7"):
        for item in chain:
            got.append(item)
    chain.close()
    assert got == list(range(7))


def test_a_source_error_reaches_the_consumer() -> None:
    def source() -> Iterator[int]:
        yield 1
        raise OSError("the disk went away")

    chain = Chain(source(), [Stage("a", lambda x: x)])
    with pytest.raises(OSError, match="disk"):
        list(chain)
    chain.close()


def test_queues_are_bounded_when_the_consumer_stalls() -> None:
    read = []

    def source() -> Iterator[int]:
        for i in range(1000):
            read.append(i)
            yield i

    chain = Chain(source(), [Stage("a", lambda x: x), Stage("b", lambda x: x)], depth=2)
    it = iter(chain)
    assert next(it) == 0
    time.sleep(0.3)  # the consumer takes nothing more: the chain fills and stops reading
    # items held: 3 queues of 2, one in each of the two stages' hands, one read but not yet put
    assert len(read) <= 1 + 3 * 2 + 2 + 1
    chain.close()


def test_close_stops_every_thread_mid_stream() -> None:
    before = threading.active_count()
    chain = Chain(iter(range(10**9)), [Stage("a", _jittered(1), workers=2)])
    it = iter(chain)
    for _ in range(5):
        next(it)
    chain.close()
    assert threading.active_count() == before


@given(st.lists(st.floats(0.0, 5.0), min_size=1, max_size=200))
@settings(max_examples=50, deadline=None)
def test_latency_percentiles_are_within_a_bin_of_numpys(seconds: list[float]) -> None:
    latency = Latency()
    for s in seconds:
        latency.add(s)
    ms = 1e3 * np.asarray(seconds)
    for q in (50, 95, 100):
        exact = float(np.percentile(ms, q, method="inverted_cdf"))
        assert exact <= latency.percentile(q) <= exact + 1.0 + 1e-6


def test_latency_is_none_before_any_frame() -> None:
    assert Latency().to_dict() == {"p50": None, "p95": None, "max": None}
