"""``crowdtrack batch``: every source of a manifest tracked in parallel on a Ray cluster, one table at the end.

:func:`plan_batch` reads and checks the whole manifest (:mod:`crowdtrack.io.batch_manifest`) and
the output folder before anything runs: a bad row is one line and exit code 2, not a failure
found hours later. :func:`run_batch` then starts (or joins, with ``address``) a Ray cluster and
runs one task per source on a pool of worker actors (:mod:`crowdtrack.jobs._batch_worker`), each
holding the networks, each task the library job of ``crowdtrack track`` into ``DIR/<source>/``.

What must hold, and how it does:

* **failures isolated**: a source's own error (a corrupt video, bad telemetry) is caught in its
  task and recorded with its one line; the batch goes on;
* **a dead worker**: Ray restarts the actor and retries its task (``max_restarts``,
  ``max_task_retries``); the retry tracks the source again with ``overwrite``, clearing the
  half-written folder; a source is complete only once its record is written (after its files),
  and a retry that finds the record does nothing: no source is written twice;
* **resumable**: ``resume`` skips the sources whose record says done and redoes the rest.

At the end, the sources with ground truth are scored on the same workers and
:func:`write_report` writes ``DIR/batch.json`` and ``DIR/batch.md``.
"""

from __future__ import annotations

import time
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdtrack.errors import ConfigError, CrowdtrackError, InputError
from crowdtrack.io.batch_manifest import BatchSource, SourceOptions, read_manifest
from crowdtrack.io.batch_records import RECORDS, read_record
from crowdtrack.io.outputs import check_output_folder, make_output_folder, write_json
from crowdtrack.jobs._batch_worker import BatchWorker, ProgressBoard, SourceTask
from crowdtrack.jobs._ray import BLAS_DEFAULT, Cluster, connect, import_ray, sizes
from crowdtrack.jobs.batch_report import write_report

#: Times Ray restarts a dead worker, and retries the task it was running.
RESTARTS = 3
#: Seconds between two looks of the driver at the running tasks (and two progress updates).
POLL_S = 0.5


@dataclass(frozen=True, slots=True)
class BatchPlan:
    """A checked batch: its sources, where they go, and which are already complete (``resume``)."""

    manifest: Path
    out: Path
    sources: tuple[BatchSource, ...]
    complete: frozenset[str] = frozenset()
    overwrite: bool = False

    @property
    def todo(self) -> tuple[BatchSource, ...]:
        """The sources still to track."""
        return tuple(s for s in self.sources if s.name not in self.complete)


@dataclass(frozen=True, slots=True)
class BatchProgress:
    """Where a running batch is: sources done, failed and running (with their frames done and worker
    process), and the frames per second of the whole cluster since the first task started."""

    total: int
    done: int
    failed: int
    running: dict[str, int] = field(default_factory=dict)
    pids: dict[str, int] = field(default_factory=dict)
    fps: float = 0.0


@dataclass(frozen=True, slots=True, eq=False)
class BatchResult:
    """What a batch did: a record per source (in manifest order), the pooled metrics, its timings."""

    out: Path
    records: tuple[dict, ...]
    pooled: dict | None
    facts: dict

    @property
    def failed(self) -> list[dict]:
        """Records of the sources that failed."""
        return [r for r in self.records if r["status"] != "done"]


def plan_batch(manifest: str | Path, out: str | Path, *, defaults: SourceOptions = SourceOptions(),
               resume: bool = False, overwrite: bool = False) -> BatchPlan:
    """Read and check a manifest and the output folder; nothing is written.

    Raises:
        CrowdtrackError: for a bad manifest, a source's bad option (named with the source), or an
            output folder that is neither new, nor a batch's with ``resume`` or ``overwrite``.
    """
    # absolute paths: the workers of a cluster do not run in this folder
    manifest, out = Path(manifest).absolute(), Path(out).absolute()
    if resume and overwrite:
        raise ConfigError("--resume", "continues the batch in --out; --overwrite would replace it: give one of them")
    sources = read_manifest(manifest, defaults)
    for source in sources:
        _check_source(manifest, source)
    if resume:
        if not (out / "batch.json").is_file():
            raise InputError(out, "holds no batch to resume (no batch.json); start it without --resume")
        check_output_folder(out, "--out")
        return BatchPlan(manifest, out, sources, frozenset(s.name for s in sources if _complete(out, s)))
    check_output_folder(out, "--out", fresh=True, overwrite=overwrite)
    return BatchPlan(manifest, out, sources, overwrite=overwrite)


def _check_source(manifest: Path, source: BatchSource) -> None:
    """Refuse a source's options, telemetry, camera file and ground truth as ``crowdtrack track`` and
    the metrics at the end would, naming the source: found by a worker, they would only fail the
    source (or, for the ground truth, leave it without metrics) after the whole batch ran."""
    from crowdtrack.jobs.track_video import assumed_altitude, check_camera_file, online_settings, weight_files
    from crowdtrack.track.lag import lag_frames

    o = source.options
    try:
        altitude = assumed_altitude(o.dataset, o.altitude_m, source.telemetry)
        online_settings(o.tracker, list(o.overrides), altitude_m=altitude, lag_s=o.lag_s)
        if o.lag_s is not None:
            lag_frames(o.lag_s, 25.0)
        weight_files(o.weights)
        _check_telemetry(source.telemetry)
        check_camera_file(source.camera)
        _check_gt(source.gt)
    except CrowdtrackError as err:
        raise InputError(manifest, f"source {source.name}: {' '.join(str(err).split())}") from None


def _check_telemetry(telemetry: Path | None) -> None:
    """Read a source's telemetry as ``crowdtrack track`` reads it for the altitudes (crowdtrack's CSV by
    its own lenient rules, other formats whole); what needs the video (its length) is checked by the
    worker."""
    from crowdtrack.io.telemetry import read_altitudes, read_telemetry, sniff_file

    if telemetry is None:
        return
    if sniff_file(telemetry) == "crowdtrack":
        read_altitudes(telemetry)
    else:
        read_telemetry(telemetry)


def _check_gt(gt: Path | None) -> None:
    """Read a source's ground truth as the metrics will (``seqinfo.ini`` and ``gt/gt.txt`` in the folder),
    so that a wrong folder is refused now rather than leaving the source without metrics at the end."""
    from crowdtrack.io.sequences import read_gt_sequence

    if gt is None:
        return
    if not gt.is_dir():
        raise InputError(gt, "is not a folder; gt names a sequence folder (with seqinfo.ini and gt/gt.txt)")
    if not (gt / "seqinfo.ini").exists() and (gt.parent / "seqinfo.ini").is_file() and (gt / "gt.txt").exists():
        raise InputError(gt, "is the gt/ folder inside a sequence; gt names the sequence folder (with seqinfo.ini "
                             f"and gt/gt.txt): give {gt.parent}")
    read_gt_sequence(gt.parent, gt.name)


def _complete(out: Path, source: BatchSource) -> bool:
    """Whether a source of an earlier run of the batch in ``out`` is complete (its record says done,
    for this very source with these options, and its run's summary is there)."""
    record = read_record(out, source.name)
    return (record is not None and record.get("status") == "done" and record.get("identity") == source.identity()
            and (out / source.name / "summary.json").is_file())


def run_batch(plan: BatchPlan, cluster: Cluster = Cluster(),
              progress: Callable[[BatchProgress], None] | None = None) -> BatchResult:
    """Track every source of ``plan`` still to do on a Ray cluster, score those with ground truth, and
    write ``batch.json`` and ``batch.md`` in ``plan.out``.

    A Ray already initialised in this process (a test's cluster) is used as it is and left running;
    otherwise Ray is started (or joined) here and shut down at the end.
    """
    ray = import_ray("crowdtrack batch")
    started = time.perf_counter()
    owned = not ray.is_initialized()
    workers, threads = connect(ray, cluster) if owned else sizes(ray, cluster, local=False)
    up_s = time.perf_counter() - started
    try:
        make_output_folder(plan.out, clear=plan.overwrite)
        write_json(plan.out / "batch.json", {"finished": False, "manifest": str(plan.manifest),
                                             "sources": [s.name for s in plan.sources]})
        (plan.out / RECORDS).mkdir(exist_ok=True)
        pool = _Pool(ray, workers, threads)
        records = pool.track([SourceTask(s, plan.out) for s in plan.todo], len(plan.sources), len(plan.complete),
                             progress)
        done = {r["name"]: r for r in records}
        for s in plan.sources:
            if s.name not in done:
                done[s.name] = {**(read_record(plan.out, s.name) or {}), "ran": False}
        ordered = [done[s.name] for s in plan.sources]
        pooled = pool.evaluate(plan.sources, ordered, plan.out)
        facts = {"workers": workers, "threads_per_worker": threads, "address": cluster.address or "local",
                 "ray_start_s": up_s, "worker_load_s": pool.load_s(), "wall_s": time.perf_counter() - started}
    finally:
        if owned:
            ray.shutdown()
    result = BatchResult(plan.out, tuple(ordered), pooled, facts)
    write_report(result.out, plan.manifest, result.records, result.pooled, result.facts)
    return result


class _Pool:
    """The worker actors and the progress board, and the loop that keeps every worker busy."""

    def __init__(self, ray: Any, workers: int, threads: int) -> None:
        self.ray = ray
        self.threads = threads
        self.board_name = f"crowdtrack-batch-board-{uuid.uuid4().hex}"
        self.board = ray.remote(num_cpus=0)(ProgressBoard).options(name=self.board_name).remote()
        self.actor_class = ray.remote(num_cpus=threads, max_restarts=RESTARTS, max_task_retries=RESTARTS,
                                      runtime_env=BLAS_DEFAULT)(BatchWorker)
        self.actors = [self._new() for _ in range(workers)]

    def _new(self) -> Any:
        return self.actor_class.remote(self.threads, self.board_name)

    def load_s(self) -> list[float]:
        """Each worker's model load, s."""
        facts = self.ray.get([a.facts.remote() for a in self.actors])
        return [round(f["load_s"], 3) for f in facts]

    def track(self, tasks: list[SourceTask], total: int, complete: int,
              progress: Callable[[BatchProgress], None] | None) -> list[dict]:
        """Run every task, a worker taking the next as soon as it is free; records in finishing order."""
        ray = self.ray
        queue, idle = deque(tasks), list(self.actors)
        pending: dict[Any, tuple[SourceTask, Any, float]] = {}
        records: list[dict] = []
        start = time.perf_counter()
        while queue or pending:
            while queue and idle:
                task, actor = queue.popleft(), idle.pop()
                pending[actor.track.remote(task)] = (task, actor, time.perf_counter())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            for ref in ready:
                task, actor, sent = pending.pop(ref)
                record, actor = self._result(ref, task, actor)
                record.update(ran=True, task_s=time.perf_counter() - sent)
                records.append(record)
                idle.append(actor)
            if progress is not None:
                progress(self._progress(records, pending, total, complete, start))
        return records

    def _result(self, ref: Any, task: SourceTask, actor: Any) -> tuple[dict, Any]:
        """A task's record, or the failure Ray reports (a worker that died more than :data:`RESTARTS`
        times, an error that is a bug): the source fails, the batch goes on (with a new worker in
        place of a dead one)."""
        from ray.exceptions import ActorDiedError, RayError

        try:
            return self.ray.get(ref), actor
        except RayError as err:
            cause = getattr(err, "cause", None)  # a RayTaskError's own exception
            what = cause if isinstance(cause, Exception) else err
            first = next((ln for ln in str(what).splitlines() if ln.strip()), "")
            record = {"name": task.source.name, "source": str(task.source.source), "status": "failed",
                      "error": f"{type(what).__name__}: {first.strip()[:300]}"}
            if isinstance(err, ActorDiedError):
                self.actors[self.actors.index(actor)] = actor = self._new()
            return record, actor

    def _progress(self, records: list[dict], pending: dict, total: int, complete: int,
                  start: float) -> BatchProgress:
        frames, pids = self.ray.get(self.board.snapshot.remote())
        running = {t.source.name: frames.get(t.source.name, 0) for t, _, _ in pending.values()}
        finished = sum(r.get("frames", 0) for r in records)
        elapsed = max(time.perf_counter() - start, 1e-9)
        return BatchProgress(total, complete + sum(r["status"] == "done" for r in records),
                             sum(r["status"] != "done" for r in records), running,
                             {n: pids[n] for n in running if n in pids}, (finished + sum(running.values())) / elapsed)

    def evaluate(self, sources: tuple[BatchSource, ...], records: list[dict], out: Path) -> dict | None:
        """Score every complete source with ground truth on the workers: each record gets its
        metrics (or why not); returns the pooled metrics (None: no source had ground truth)."""
        from crowdtrack.metrics.evaluate import combine

        jobs = [(s, r) for s, r in zip(sources, records, strict=True) if s.gt is not None and r.get("status") == "done"]
        refs = [self.actors[i % len(self.actors)].evaluate.remote(s.name, s.gt, out / s.name / "tracks.txt")
                for i, (s, _) in enumerate(jobs)]
        results = []
        for (_, record), value in zip(jobs, self.ray.get(refs), strict=True):
            if isinstance(value, str):
                record["metrics_error"] = value
            else:
                record["metrics"] = combine([value]).summary()
                results.append(value)
        return combine(results).summary() if results else None


__all__ = ["BatchPlan", "BatchProgress", "BatchResult", "Cluster", "plan_batch", "run_batch"]
