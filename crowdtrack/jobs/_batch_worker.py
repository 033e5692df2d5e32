"""A worker of ``crowdtrack batch``: one Ray actor that holds the networks and tracks source after source.

The localiser and the crop classifier are loaded once, when the worker starts (and once more for
each other ``weights`` a source names), not once per video; the worker's torch and OpenCV threads
are set to its share of the node's cores, so that workers side by side do not oversubscribe
them. Each source is the library job of ``crowdtrack track``
(:func:`crowdtrack.jobs.track_video.track_video`) into ``DIR/<source>/``, then its record
(:mod:`crowdtrack.io.batch_records`) marks it complete. The worker is a plain class: Ray makes it
an actor (:func:`crowdtrack.jobs.batch.run_batch`), and tests may call it directly.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from crowdtrack.errors import CrowdtrackError
from crowdtrack.io.batch_manifest import BatchSource
from crowdtrack.io.batch_records import append_event, read_record, write_record

if TYPE_CHECKING:
    from crowdtrack.jobs._online import OnlineProgress
    from crowdtrack.metrics.evaluate import SequenceResult

#: Seconds between two progress reports of a worker.
REPORT_EVERY_S = 0.5


@dataclass(frozen=True, slots=True)
class SourceTask:
    """One source to track into ``out / source.name``."""

    source: BatchSource
    out: Path


def track_kwargs(source: BatchSource) -> dict[str, Any]:
    """The keyword arguments of :func:`track_video` for a source: what ``crowdtrack track`` gets from
    the same options."""
    o = source.options
    bare = source.telemetry is None  # the batch's --altitude / --preset are for the sources without telemetry
    return {"telemetry": source.telemetry, "camera": source.camera, "weights": o.weights, "tracker": o.tracker,
            "overrides": list(o.overrides), "altitude_m": o.altitude_m if bare else None,
            "dataset": o.dataset if bare else None, "report": o.report, "lag_s": o.lag_s}


class BatchWorker:
    """Tracks sources with networks loaded once.

    Args:
        threads: torch and OpenCV threads (the worker's share of the node's cores).
        board: the name of a progress board actor (:class:`ProgressBoard`), or None.
    """

    def __init__(self, threads: int, board: str | None = None) -> None:
        import cv2
        import torch

        torch.set_num_threads(threads)
        cv2.setNumThreads(threads)
        self.threads = threads
        self.board = _actor(board) if board is not None else None
        self._models: dict[str, tuple[Any, Any]] = {}
        started = time.perf_counter()
        self._load(None)
        self.load_s = time.perf_counter() - started

    def facts(self) -> dict[str, Any]:
        """The worker's process, node and model load time (what the tests and the benchmark read)."""
        return {"pid": os.getpid(), "host": socket.gethostname(), "node": _node_id(), "threads": self.threads,
                "load_s": self.load_s}

    def _load(self, weights: Path | None) -> tuple[Any, Any]:
        from crowdtrack.io.weights import load_classifier, load_localiser
        from crowdtrack.jobs.track_video import weight_files

        key = str(weights)
        if key not in self._models:
            localiser, classifier = weight_files(weights)
            self._models[key] = (load_localiser(localiser), load_classifier(classifier))
        return self._models[key]

    def track(self, task: SourceTask) -> dict[str, Any]:
        """Track one source and write its record; a source already complete (a retry of a task whose
        worker died after finishing it) is returned as it is, not tracked again."""
        from crowdtrack.jobs.track_video import track_video

        name = task.source.name
        earlier = read_record(task.out, name)
        if earlier is not None and earlier.get("status") == "done" and earlier.get("identity") == \
                task.source.identity():
            return earlier
        about = {"name": name, "pid": os.getpid(), "node": _node_id()}
        append_event(task.out, {"event": "start", **about, "time": time.time()})
        started = time.perf_counter()
        record: dict[str, Any] = {"name": name, "source": str(task.source.source), "pid": os.getpid(),
                                  "node": _node_id(), "host": socket.gethostname(), "started_at": time.time(),
                                  "identity": task.source.identity()}
        try:
            run = track_video(task.source.source, task.out / name, overwrite=True, progress=self._reporter(name),
                              models=self._load(task.source.options.weights), **track_kwargs(task.source))
        except (CrowdtrackError, OSError) as err:
            record.update(status="failed", error=" ".join(str(err).split()), track_s=time.perf_counter() - started)
        else:
            summary = run.summary
            record.update(status="done", error=None, frames=int(summary["frames"]),
                          unique_count=int(summary["unique_count"]), fps=float(summary["fps"]),
                          track_s=time.perf_counter() - started, notes=list(run.notes))
        write_record(task.out, name, record)
        append_event(task.out, {"event": record["status"], **about, "time": time.time()})
        return record

    def _reporter(self, name: str) -> Callable[[OnlineProgress], None] | None:
        if self.board is None:
            return None
        last = [0.0]
        pid = os.getpid()

        def report(at: OnlineProgress) -> None:
            now = time.monotonic()
            if now - last[0] >= REPORT_EVERY_S:
                last[0] = now
                self.board.report.remote(name, at.frame, pid)

        return report

    def evaluate(self, name: str, gt: Path, tracks: Path) -> SequenceResult | str:
        """The paper's metrics of one source's tracks against its ground truth (or the one-line reason
        they cannot be computed)."""
        from crowdtrack.io.mot import read_mot
        from crowdtrack.io.sequences import read_gt_sequence
        from crowdtrack.metrics.evaluate import evaluate_sequence

        try:
            truth = read_gt_sequence(gt.parent, gt.name)
            pred = read_mot(tracks, num_frames=truth.info.length, what="tracks")
            return evaluate_sequence(name, truth.table, pred, truth.info.length)
        except (CrowdtrackError, OSError) as err:
            return " ".join(str(err).split())


class ProgressBoard:
    """Where workers report the frames done of the source they track (a Ray actor of no CPU)."""

    def __init__(self) -> None:
        self.frames: dict[str, int] = {}
        self.pids: dict[str, int] = {}

    def report(self, name: str, frames: int, pid: int) -> None:
        """A worker's source ``name`` has ``frames`` frames done."""
        self.frames[name] = frames
        self.pids[name] = pid

    def snapshot(self) -> tuple[dict[str, int], dict[str, int]]:
        """Frames done and worker process of every source reported so far."""
        return dict(self.frames), dict(self.pids)


def _actor(name: str) -> Any:
    import ray

    return ray.get_actor(name)


def _node_id() -> str | None:
    """The Ray node this process runs on (None outside Ray)."""
    try:
        import ray
    except ImportError:
        return None
    return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None


__all__ = ["BatchWorker", "ProgressBoard", "SourceTask", "track_kwargs"]
