"""The correlation-filter bank: cost per frame against the number of filters, and how well it follows.

A synthetic 16 x 540 x 960 feature map (a 1080p frame's, at half resolution): K objects as blobs
with their own per-channel widths and amplitudes (appearance signatures), noise, rectified; the
objects random-walk about 0.6 px per frame (feature px). All K filters are made on frame 0 and then
stepped for 30 frames with no detections at all. Printed per K: milliseconds to create them, the
median step, microseconds per filter and step, and the median and 90th-percentile error after the
30 frames (feature px). One thread.

Usage::

    python benchmarks/dcf_speed.py [--filters 50,200,500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.fft

from crowdtrack.track.dcf import DcfConfig, FilterBank

C, H, W = 16, 540, 960


def feature_map(centres: np.ndarray, width: np.ndarray, amplitude: np.ndarray, rng: np.random.Generator
                ) -> np.ndarray:
    out = rng.normal(0.0, 0.02, (C, H, W)).astype(np.float32)
    offsets = np.arange(-8, 9)
    for (cx, cy), sigma, amp in zip(centres, width, amplitude, strict=True):  # benchmark scene set-up only
        xs = np.clip(int(cx) + offsets, 0, W - 1)
        ys = np.clip(int(cy) + offsets, 0, H - 1)
        d2 = ((xs + 0.5 - cx) ** 2)[None, :] + ((ys + 0.5 - cy) ** 2)[:, None]
        out[:, ys[:, None], xs[None, :]] += amp[:, None, None] * np.exp(-d2[None] / (2 * sigma[:, None, None] ** 2))
    return np.maximum(out, 0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--filters", default="50,200,500")
    args = parser.parse_args()
    print("| filters | create ms | step ms (median) | us per filter and step | error median / p90, feature px |")
    print("|---|---|---|---|---|")
    with scipy.fft.set_workers(1):
        for k in (int(v) for v in args.filters.split(",")):
            rng = np.random.default_rng(k)
            pos = rng.uniform([20, 20], [W - 20, H - 20], (k, 2))
            velocity = rng.uniform(-0.6, 0.6, (k, 2))
            width, amplitude = rng.uniform(1.0, 3.0, (k, C)), rng.uniform(0.2, 1.0, (k, C))
            start = pos.copy()
            maps = [feature_map(pos, width, amplitude, rng)]
            for _ in range(30):
                pos = np.clip(pos + velocity, 10, [W - 10, H - 10])
                maps.append(feature_map(pos, width, amplitude, rng))
            bank = FilterBank(DcfConfig())
            t0 = time.perf_counter()
            bank.create(np.arange(k), maps[0], start * 2.0, 10.0, 0.5)
            create_ms = (time.perf_counter() - t0) * 1e3
            steps = []
            for m in maps[1:]:
                t0 = time.perf_counter()
                est, _ = bank.step(m, 0.5)
                steps.append(time.perf_counter() - t0)
            error = np.hypot(*(est / 2.0 - pos).T)
            step_ms = float(np.median(steps)) * 1e3
            print(f"| {k} | {create_ms:.1f} | {step_ms:.1f} | {step_ms * 1e3 / k:.0f} | "
                  f"{np.median(error):.2f} / {np.percentile(error, 90):.2f} |")


if __name__ == "__main__":
    main()
