"""Speed and memory of ``crowdtrack eval`` against TrackEval on real ground truth.

Derives predictions from each ground-truth sequence with the seeded perturbation model
(``crowdtrack perturb`` defaults, seed 0), then times

* crowdtrack: reading the files and computing every metric (HOTA, point HOTA, CLEAR, Identity,
  counts, T-mAP / T-AP@10/15/20), in this process;
* TrackEval 1.3.0 with the paper's configuration: HOTA, CLEAR and Identity only (its part).

Usage::

    python benchmarks/eval_speed.py [--data ../shared/data/gt/dronecrowd] [--skip-trackeval]

Peak memory is the process's maximum resident set size after the crowdtrack run (TrackEval
runs afterwards).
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
from crowdtrack.metrics.evaluate import EvalConfig
from crowdtrack.sim.perturb import PerturbConfig, perturb_tracks
from crowdtrack.workflows import evaluate_folders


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
    ours = {}
    for jobs in sorted({1, args.jobs}):
        t0 = time.perf_counter()
        result = evaluate_folders(args.data, work / "pred", config=EvalConfig(), jobs=jobs)
        ours[jobs] = time.perf_counter() - t0
        summary = result.summary()
        peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"crowdtrack, {jobs} process(es) (read + every metric): {ours[jobs]:.2f} s, peak RSS {peak_mib:.0f} MiB")
    print(f"  HOTA {summary['HOTA']:.4f}  T-mAP {summary['T-mAP']:.2f}  IDSW {summary['IDSW']}")
    if args.skip_trackeval:
        return
    sys.path.insert(0, str(Path(__file__).parents[1]))
    from tests.helpers.reference import run_trackeval

    for cores in sorted({1, args.jobs}):
        t0 = time.perf_counter()
        ref = run_trackeval(args.data, work / "pred", names, work, cores=cores)
        theirs = time.perf_counter() - t0
        print(f"TrackEval, {cores} process(es) (HOTA + CLEAR + Identity): {theirs:.2f} s "
              f"-> crowdtrack is {theirs / ours[cores]:.1f}x faster at the same count, "
              f"{theirs / min(ours.values()):.1f}x at its best")
    hota_ref = float(np.mean([ref[n]["HOTA(0)"] for n in names]))
    print(f"  TrackEval HOTA {hota_ref:.4f}, difference {abs(hota_ref - summary['HOTA']):.2e}")


if __name__ == "__main__":
    main()
