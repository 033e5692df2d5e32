"""How fast a DOT-lite of other widths could be: the network alone, untrained, on a 1080p input.

Usage::

    python benchmarks/localise_layout_speed.py [--threads 1,2] [--repeats 5]

Each layout is a ``DotLiteConfig`` (stem, encoder widths, decoder widths) with random weights,
prepared as for inference (``fuse_for_inference``: batch norms folded, channels-last) and run on a
1 x 3 x 1088 x 1920 input; the median of ``--repeats`` calls after a warm-up is printed per thread
count. Speed does not depend on the weights, so this says what a retrained network of that layout
would cost before anyone spends hours training it. The last decoder stage always has 16 channels:
it is the feature map the correlation filters read, at half the frame's resolution. The two
narrowest layouts show what that stage and the full-resolution front cost by themselves.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from crowdtrack.localise.dot_lite import DotLite, DotLiteConfig, fuse_for_inference

LAYOUTS: dict[str, DotLiteConfig] = {
    "shipped": DotLiteConfig(),
    "fast (half widths)": DotLiteConfig(8, (12, 16, 24, 32), (24, 16, 12, 16)),
    "quarter widths": DotLiteConfig(4, (6, 8, 12, 16), (12, 8, 6, 16)),
    "width 4, last stage 16": DotLiteConfig(4, (4, 4, 4, 4), (4, 4, 4, 16)),
    "width 2, last stage 16": DotLiteConfig(2, (2, 2, 2, 2), (2, 2, 2, 16)),
}


def median_ms(model: torch.nn.Module, x: torch.Tensor, repeats: int) -> float:
    """Median wall time of one forward pass, ms (after one warm-up call)."""
    with torch.inference_mode():
        model(x)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            model(x)
            times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.manual_seed(0)
    x = torch.rand(1, 3, 1088, 1920).contiguous(memory_format=torch.channels_last)
    threads = [int(t) for t in args.threads.split(",")]
    print("| layout | parameters | " + " | ".join(f"{t} thread(s), ms" for t in threads) + " |")
    print("|---|---|" + "---|" * len(threads))
    for name, config in LAYOUTS.items():
        model = fuse_for_inference(DotLite(config).eval())
        cells = []
        for t in threads:
            torch.set_num_threads(t)
            cells.append(f"{median_ms(model, x, args.repeats):.0f}")
        params = sum(p.numel() for p in DotLite(config).parameters())
        print(f"| {name} | {params:,} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
