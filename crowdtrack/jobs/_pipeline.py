"""Stages that overlap: each frame passes a chain of threads joined by bounded queues.

Decoding, the localiser and the camera motion estimate spend their time in FFmpeg, PyTorch and
OpenCV, which release the GIL, so a thread per stage lets one frame be decoded while the one
before it is localised and the one before that compensated, and on two cores the frame rate
approaches the slowest stage's rather than the sum of all. The queues are bounded (``depth``
frames each), so memory stays a few frames however slow the last stage is, and a frame's time in
the chain is at most a few stages' work.

The chain is deterministic: every stage takes the frames in order, one at a time, so the results
are those of running the stages one after the other. An error in a stage ends the chain and is
raised where the frames are consumed, and closing the consumer (a stop at a frame boundary, or the
end) stops the threads: what was in flight is dropped, as a resumed run decodes it again.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

#: How long a blocked thread waits before looking whether the chain was closed, s.
_POLL_S = 0.05
#: Latencies are counted in bins of this width, ms, up to :data:`_LATENCY_MAX_MS` (bounded memory over a
#: run of any length, percentiles to the bin).
_LATENCY_BIN_MS, _LATENCY_MAX_MS = 1.0, 60_000.0


class _End:
    """The chain's last item: the source is exhausted."""


@dataclass(frozen=True, slots=True)
class _Failed:
    """A stage's error, passed down the chain to be raised where the frames are consumed."""

    error: BaseException


@dataclass(frozen=True, slots=True)
class Stage:
    """One step of the chain: ``work(item) -> item`` in its own thread, or in ``workers`` threads that
    take turns (item k to one, k + 1 to the next) and hand their results on in the items' order.

    Several workers suit a stage whose work does not parallelise well inside itself: two one-thread
    localisers on two cores, each on its own frame, outrun one two-thread localiser.
    """

    name: str
    work: Callable[[object], object]
    workers: int = 1


@dataclass
class StageClock:
    """Per stage: seconds spent working, and the frames it handled."""

    busy_s: dict[str, float] = field(default_factory=dict)
    frames: dict[str, int] = field(default_factory=dict)

    def add(self, name: str, seconds: float) -> None:
        self.busy_s[name] = self.busy_s.get(name, 0.0) + seconds
        self.frames[name] = self.frames.get(name, 0) + 1


class Chain:
    """``source`` items through ``stages``, each in its own thread; iterate to take the results in order.

    ``source`` is read in a thread of its own (named ``source_name``), so its decoding overlaps too.
    ``clock.busy_s`` has each stage's working seconds, ``depths()`` how many items wait before each.
    """

    def __init__(self, source: Iterable[object], stages: list[Stage], depth: int = 2,
                 source_name: str = "decode") -> None:
        self.clock = StageClock()
        self._closed = threading.Event()
        self._queues: list[queue.Queue] = [queue.Queue(maxsize=depth) for _ in range(len(stages) + 1)]
        self.names = [source_name, *(s.name for s in stages)]
        self._threads = [threading.Thread(target=self._read, args=(iter(source), source_name), daemon=True,
                                          name=f"crowdtrack-{source_name}")]
        self._turns = [_Turns() for _ in stages]
        self._threads += [threading.Thread(target=self._apply, args=(s, self._queues[i], self._queues[i + 1],
                                                                      self._turns[i]),
                                           daemon=True, name=f"crowdtrack-{s.name}-{k}")
                          for i, s in enumerate(stages) for k in range(s.workers)]
        for thread in self._threads:
            thread.start()

    def depths(self) -> list[int]:
        """Items waiting in front of each stage and of the consumer."""
        return [q.qsize() for q in self._queues]

    def __iter__(self) -> Iterator[object]:
        last = self._queues[-1]
        while True:
            item = last.get()
            if isinstance(item, _End):
                return
            if isinstance(item, _Failed):
                raise item.error
            yield item

    def close(self) -> None:
        """Stop the threads (what is in flight is dropped) and wait for them."""
        self._closed.set()
        for q in self._queues:  # unblock a thread waiting to put
            while True:
                try:
                    q.get_nowait()
                except queue.Empty:
                    break
        for thread in self._threads:
            thread.join(timeout=30.0)

    def _put(self, q: queue.Queue, item: object) -> bool:
        while not self._closed.is_set():
            try:
                q.put(item, timeout=_POLL_S)
                return True
            except queue.Full:
                continue
        return False

    def _read(self, items: Iterator[object], name: str) -> None:
        out = self._queues[0]
        try:
            while not self._closed.is_set():
                t0 = time.perf_counter()
                item = next(items, _End())
                self.clock.add(name, time.perf_counter() - t0)
                if not self._put(out, item) or isinstance(item, _End):
                    return
        except BaseException as err:  # noqa: BLE001 (handed to the consumer, which raises it)
            self._put(out, _Failed(err))

    def _apply(self, stage: Stage, inbox: queue.Queue, out: queue.Queue, turns: _Turns) -> None:
        while not self._closed.is_set():
            with turns.taking:  # the item and its place in the order are taken together
                try:
                    item = inbox.get(timeout=_POLL_S)
                except queue.Empty:
                    continue
                place = turns.next_in
                turns.next_in += 1
            if isinstance(item, _End | _Failed):
                if turns.wait(place, self._closed):
                    if not turns.ended:  # the first worker to get the end hands it on, after every result
                        turns.ended = self._put(out, item)
                    turns.done(place)
                with contextlib.suppress(queue.Full):  # and leaves it for the stage's other workers
                    inbox.put_nowait(item)
                return
            try:
                t0 = time.perf_counter()
                result = stage.work(item)
                self.clock.add(stage.name, time.perf_counter() - t0)
            except BaseException as err:  # noqa: BLE001 (handed to the consumer, which raises it)
                result = _Failed(err)
            if not turns.wait(place, self._closed):
                return
            handed = self._put(out, result)
            turns.done(place)
            if not handed or isinstance(result, _Failed):
                return


class _Turns:
    """The order a stage's workers hand their results on in: the order their items came."""

    def __init__(self) -> None:
        self.taking = threading.Lock()
        self.next_in = 0
        self.next_out = 0
        self.ended = False
        self.turn = threading.Condition()

    def wait(self, place: int, closed: threading.Event) -> bool:
        """Wait until the result of ``place`` is next (False: the chain was closed)."""
        with self.turn:
            while self.next_out != place:
                if closed.is_set():
                    return False
                self.turn.wait(timeout=_POLL_S)
        return True

    def done(self, place: int) -> None:
        with self.turn:
            self.next_out = place + 1
            self.turn.notify_all()


class Latency:
    """Percentiles of per-frame latencies over a whole run, in bounded memory (1 ms bins)."""

    def __init__(self) -> None:
        self.counts = np.zeros(int(_LATENCY_MAX_MS / _LATENCY_BIN_MS) + 1, np.int64)

    def add(self, seconds: float) -> None:
        self.counts[min(int(1e3 * seconds / _LATENCY_BIN_MS), len(self.counts) - 1)] += 1

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile, ms (the upper edge of its bin; None before any frame)."""
        total = int(self.counts.sum())
        if total == 0:
            return None
        rank = int(np.searchsorted(np.cumsum(self.counts), q / 100.0 * total))
        return (rank + 1) * _LATENCY_BIN_MS

    def to_dict(self) -> dict[str, float | None]:
        return {"p50": self.percentile(50), "p95": self.percentile(95), "max": self.percentile(100)}
