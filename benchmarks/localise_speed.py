"""DOT-lite speed: frames per second of the whole localiser call (normalise, network, peaks, features).

Usage::

    python benchmarks/localise_speed.py [--width 960 --height 544] [--frames 20]

Random weights (speed does not depend on them), batch 1, batch norm folded, channels-last; one
and two torch threads. The issue's target: 15 fps at 960 x 544 with features on this 2-core CPU.

On a shared virtual machine the hypervisor may run other guests on our cores ("steal" time in
/proc/stat): wall-clock rates then fall while the CPU time per frame does not, so both are
printed with the steal share of the run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from crowdtrack.localise.dot_lite import DotLite, fold_input_normalisation, fuse_for_inference
from crowdtrack.localise.infer import Localiser
from crowdtrack.localise.train import RGB_MEAN, RGB_STD


def cpu_ticks() -> np.ndarray | None:
    """The machine's CPU time counters (user ... steal) from /proc/stat, or None off Linux."""
    stat = Path("/proc/stat")
    return np.array(stat.read_text().split()[1:9], dtype=np.int64) if stat.exists() else None


def steal_share(before: np.ndarray | None, after: np.ndarray | None) -> str:
    if before is None or after is None:
        return ""
    spent = after - before
    return f", hypervisor steal {spent[7] / max(spent.sum(), 1):.0%} of the CPUs"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=960)
    parser.add_argument("--height", type=int, default=544)
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    torch.manual_seed(0)
    model = fold_input_normalisation(fuse_for_inference(DotLite()), RGB_MEAN, RGB_STD)
    localiser = Localiser(model, takes_raw_bgr=True)  # as crowdtrack.io.weights.load_localiser builds it
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (args.height, args.width, 3), dtype=np.uint8) for _ in range(args.frames)]
    for threads in (1, 2):
        torch.set_num_threads(threads)
        localiser(frames[0])  # warm-up
        t0, c0, ticks = time.perf_counter(), time.process_time(), cpu_ticks()
        for frame in frames:
            localiser(frame)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(f"{args.width} x {args.height}, {threads} thread(s): {wall / len(frames) * 1e3:.1f} ms per frame "
              f"({len(frames) / wall:.1f} fps wall, {cpu / len(frames) * 1e3:.1f} ms CPU per frame"
              f"{steal_share(ticks, cpu_ticks())})")


if __name__ == "__main__":
    main()
