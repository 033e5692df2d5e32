"""Camera motion compensation: cost per frame and error, at 1080p and 4K.

Frames: a ground-like texture moved by a random small similarity per frame (up to 1 degree, 1 %
zoom, 12 px), the paper's downscale factor for each size (2 and 4), one OpenCV thread. Printed per
size: milliseconds per frame (median over the frames, the whole ``update`` call: grey, resize,
flow, fit, corners for the next frame) and the largest error of the estimated warp over a grid
of points against the true one.

Usage::

    python benchmarks/cmc_speed.py [--frames 30] [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from crowdtrack.track.cmc import CameraMotionEstimator, CmcConfig


def texture(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    fine = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 2.0)
    coarse = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 12.0)
    grey = fine / fine.std() * 30 + coarse / coarse.std() * 40 + 128
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def run(width: int, height: int, frames: int, rng: np.random.Generator) -> tuple[float, float]:
    base = texture(height + 400, width + 400, rng)  # room to move without showing the border much
    cmc = CameraMotionEstimator(CmcConfig())
    total = np.eye(3)
    ms, errors = [], []
    xs, ys = np.meshgrid(np.linspace(0.2 * width, 0.8 * width, 7), np.linspace(0.2 * height, 0.8 * height, 5))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    for f in range(frames):
        step = cv2.getRotationMatrix2D((width / 2, height / 2), rng.uniform(-1, 1), 1 + rng.uniform(-0.01, 0.01))
        step[:, 2] += rng.uniform(-12, 12, 2)
        if f:
            total = np.vstack([step, [0, 0, 1]]) @ total
        frame = cv2.warpAffine(base, (total @ np.array([[1, 0, -200], [0, 1, -200], [0, 0, 1.0]]))[:2],
                               (width, height), borderMode=cv2.BORDER_REFLECT)
        t0 = time.perf_counter()
        motion = cmc.update(frame)
        ms.append((time.perf_counter() - t0) * 1e3)
        if f:
            truth = (grid - 0.5) @ step[:, :2].T + step[:, 2] + 0.5  # OpenCV's warp in crowdtrack's pixels
            errors.append(float(np.hypot(*(grid @ motion.warp[:, :2].T + motion.warp[:, 2] - truth).T).max()))
    return float(np.median(ms[1:])), float(max(errors))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    rng = np.random.default_rng(0)
    print(f"| image | downscale | ms per frame ({args.threads} OpenCV thread(s)) | largest error, px |")
    print("|---|---|---|---|")
    for width, height in ((1920, 1080), (3840, 2160)):
        ms, err = run(width, height, args.frames, rng)
        print(f"| {width} x {height} | {CmcConfig().factor_for(width):.0f} | {ms:.1f} | {err:.2f} |")


if __name__ == "__main__":
    main()
