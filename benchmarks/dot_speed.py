"""DOT speed on the CPU: milliseconds per frame of the paper's localiser at DroneCrowd geometry.

Why: full DOT (mit_b2 + Pixel Distill) costs about 160 GFLOP per 1920×1088 frame (spec A10), so whether it can run
in the loop or only offline (caching detections and features) depends on this number.

Usage::

    python benchmarks/dot_speed.py [--encoder mit_b2] [--down-scale 2] [--no-pd] [--threads 1 2] [--repeats 3]

Random weights (speed does not depend on them), batch 1, ``torch.inference_mode()``; one warm-up pass per thread
count, then ``--repeats`` timed passes. Other jobs on the machine inflate the wall times; the CPU time per pass is
printed beside them.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from crowdtrack.localise.dot import DotModel


def time_forward(model: DotModel, image: torch.Tensor, repeats: int) -> tuple[list[float], list[float]]:
    """Wall and process-CPU seconds of ``repeats`` forward passes, after one warm-up pass."""
    walls, cpus = [], []
    with torch.inference_mode():
        model(image)
        for _ in range(repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            model(image)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
    return walls, cpus


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encoder", default="mit_b2")
    parser.add_argument("--down-scale", type=int, default=2)
    parser.add_argument("--no-pd", action="store_true", help="plain DOT (bilinear resize instead of Pixel Distill)")
    parser.add_argument("--width", type=int, default=1920)
    parser.add_argument("--height", type=int, default=1088)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)
    model = DotModel(args.encoder, args.down_scale, pixel_distill=not args.no_pd).eval()
    image = torch.randn(1, 3, args.height, args.width)
    mask_h, mask_w = model.mask_size(args.height, args.width)
    print(f"DOT {model.architecture}: {args.width}x{args.height} -> {mask_w}x{mask_h}, "
          f"torch {torch.__version__}, batch 1, {args.repeats} repeats after a warm-up")
    for threads in args.threads:
        torch.set_num_threads(threads)
        walls, cpus = time_forward(model, image, args.repeats)
        print(f"{threads} thread(s): {statistics.median(walls) * 1e3:7.0f} ms/frame median wall "
              f"(min {min(walls) * 1e3:.0f}, max {max(walls) * 1e3:.0f}); "
              f"{statistics.median(cpus) * 1e3:.0f} ms CPU")


if __name__ == "__main__":
    main()
