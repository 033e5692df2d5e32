"""``crowdtrack eval`` and ``crowdtrack eval-loc``: folders of ground truth and predictions in, the paper's
metrics out (the metrics themselves are :mod:`crowdtrack.metrics`' pure functions)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.sequences import iter_sequence_pairs, read_sequence_pair, sequence_plan
from crowdtrack.jobs._ray import Cluster, ray_map
from crowdtrack.metrics.evaluate import EvalConfig, Results, SequenceResult, combine, evaluate_sequence
from crowdtrack.metrics.localisation import LocalisationResult, localisation_ap


def evaluate(
    gt_dir: str | Path,
    pred_dir: str | Path,
    *,
    seqmap: str | Path | None = None,
    allow_missing: bool = False,
    config: EvalConfig = EvalConfig(),
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
    cluster: Cluster | None = None,
) -> Results:
    """Evaluate a folder of prediction files against a folder of ground-truth sequences.

    Args:
        jobs: worker processes; sequences are independent, so each is read and scored whole in
            one worker. Results come back in sequence-list order whatever the number of jobs.
        cluster: score each sequence as one task on this Ray cluster instead (``jobs`` unused);
            the folders must be at the same paths on its nodes.
    """
    if jobs < 1:
        raise ConfigError("jobs", f"must be >= 1, got {jobs}")
    plan = sequence_plan(gt_dir, pred_dir, seqmap=seqmap, allow_missing=allow_missing)
    tasks = [(Path(gt_dir), name, path, config) for name, path in plan]
    if cluster is not None:  # absolute paths: the workers of a cluster do not run in this folder
        results = ray_map(_evaluate_task, [((g.absolute(), n, p.absolute() if p else None, c),)
                                           for g, n, p, c in tasks], cluster, "--address")
    elif jobs == 1 or len(tasks) == 1:
        results = [_evaluate_task(t) for t in tasks]
    else:
        # Largest files first, so that no long sequence starts last and keeps one worker busy alone.
        order = sorted(range(len(tasks)), key=lambda i: -_task_size(tasks[i]))
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as pool:
            done = dict(zip(order, pool.map(_evaluate_task, [tasks[i] for i in order]), strict=True))
        results = [done[i] for i in range(len(tasks))]
    if progress is not None:
        for r in results:
            progress(r.name)
    return combine(results, config)


def _task_size(task: tuple[Path, str, Path | None, EvalConfig]) -> int:
    """Bytes to read for a sequence, a proxy for the time it takes."""
    gt_dir, name, path, _ = task
    gt_file = gt_dir / name / "gt" / "gt.txt"
    return (gt_file.stat().st_size if gt_file.is_file() else 0) + (path.stat().st_size if path else 0)


def _evaluate_task(task: tuple[Path, str, Path | None, EvalConfig]) -> SequenceResult:
    gt_dir, name, path, config = task
    gt, pred = read_sequence_pair(gt_dir, name, path)
    return evaluate_sequence(name, gt.table, pred, gt.info.length, config)


def evaluate_localisation(gt_dir: str | Path, det_dir: str | Path, *, seqmap: str | Path | None = None,
                          allow_missing: bool = False) -> LocalisationResult:
    """L-AP over a folder of per-sequence detection files (MOT rows; ids are ignored).

    Raises:
        InputError: bad folders or files, or ground truth without a single point (AP is undefined).
    """
    frames, gt_xy, d_frames, d_xy, d_conf = [], [], [], [], []
    offset = 0
    for gt, det in iter_sequence_pairs(gt_dir, det_dir, seqmap=seqmap, allow_missing=allow_missing, detections=True):
        kept = gt.table.annotated()
        frames.append(kept.frame + offset)
        gt_xy.append(kept.xy)
        d_frames.append(det.frame + offset)
        d_xy.append(det.xy)
        d_conf.append(det.conf)
        offset += gt.info.length + 1  # frame keys unique across sequences
    if not sum(len(xy) for xy in gt_xy):
        raise InputError(gt_dir, f"no ground-truth points in any of its {len(gt_xy)} sequences (every gt.txt empty "
                                 "or all rows of confidence 0): localisation AP needs people to find")
    cat = np.concatenate
    return localisation_ap(cat(frames), cat(gt_xy), cat(d_frames), cat(d_xy), cat(d_conf))


__all__ = ["evaluate", "evaluate_localisation"]
