"""Speed and memory of ``crowdtrack eval`` against TrackEval on real ground truth.

Derives predictions from each ground-truth sequence with the seeded perturbation model
(``crowdtrack perturb`` defaults, seed 0), then times

* crowdtrack: reading the files and computing every metric (HOTA, point HOTA, CLEAR, Identity,
  counts, T-mAP / T-AP@10/15/20), in this process;
* TrackEval 1.3.0 with the paper's configuration: HOTA, CLEAR and Identity only (its part).

Usage::

    python benchmarks/eval_speed.py [--data ../shared/data/gt/dronecrowd] [--skip-trackeval]

Peak memory is the largest resident set size of this process or a worker after the crowdtrack
runs (TrackEval runs afterwards). Both wall and CPU time are printed: on a shared virtual machine
wall times vary with the neighbours' load, CPU times much less.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crowdtrack.io.mot import write_mot
from crowdtrack.io.sequences import list_gt_sequences, read_gt_sequence
from crowdtrack.jobs.evaluate import evaluate
from crowdtrack.metrics.evaluate import EvalConfig
from crowdtrack.sim.perturb import PerturbConfig, perturb_tracks


class _Clock:
    """Wall time and CPU time (this process and its finished children) of a block.

    CPU time is the steadier figure on a shared virtual machine, whose wall times vary with the
    load of its neighbours.
    """

    def __enter__(self) -> _Clock:
        self._wall, self._cpu = time.perf_counter(), self._cpu_now()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self._wall
        self.cpu = self._cpu_now() - self._cpu

    @staticmethod
    def _cpu_now() -> float:
        usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        return sum(u.ru_utime + u.ru_stime for u in usage)

    def __str__(self) -> str:
        return f"{self.wall:.2f} s wall, {self.cpu:.2f} s CPU"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).parents[1] / "../shared/data/gt/dronecrowd")
    parser.add_argument("--skip-trackeval", action="store_true")
    parser.add_argument("--jobs", type=int, default=2, help="also time both tools with this many processes")
    args = parser.parse_args()
    names = list_gt_sequences(args.data)
    work = Path(tempfile.mkdtemp(prefix="ct-bench-"))
    rng = np.random.default_rng(0)
    n_gt = n_pred = 0
    for n in names:
        seq = read_gt_sequence(args.data, n)
        pred = perturb_tracks(seq.table, seq.info.length, PerturbConfig(), rng)
        write_mot(work / "pred" / f"{n}.txt", pred)
        n_gt, n_pred = n_gt + len(seq.table), n_pred + len(pred)
    print(f"{len(names)} sequences, {n_gt} ground-truth points, {n_pred} predicted points")

    summary = {}
    ours: dict[int, tuple[float, float]] = {}
    for jobs in sorted({1, args.jobs}):
        with _Clock() as clock:
            result = evaluate(args.data, work / "pred", config=EvalConfig(), jobs=jobs)
        ours[jobs] = clock.wall, clock.cpu
        summary = result.summary()
        peak_mib = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        print(f"crowdtrack, {jobs} process(es) (read + every metric): {clock}, peak RSS {peak_mib / 1024:.0f} MiB")
    print(f"  HOTA {summary['HOTA']:.4f}  T-mAP {summary['T-mAP']:.2f}  IDSW {summary['IDSW']}")
    if args.skip_trackeval:
        return
    sys.path.insert(0, str(Path(__file__).parents[1]))
    from tests.helpers.reference import run_trackeval

    for cores in sorted({1, args.jobs}):
        with _Clock() as clock:
            ref = run_trackeval(args.data, work / "pred", names, work, cores=cores)
        wall, cpu = ours[cores]
        print(f"TrackEval, {cores} process(es) (HOTA + CLEAR + Identity): {clock} "
              f"-> crowdtrack is {clock.wall / wall:.1f}x faster in wall time, {clock.cpu / cpu:.1f}x in CPU time")
    hota_ref = float(np.mean([ref[n]["HOTA(0)"] for n in names]))
    print(f"  TrackEval HOTA {hota_ref:.4f}, difference {abs(hota_ref - summary['HOTA']):.2e}")


if __name__ == "__main__":
    main()
