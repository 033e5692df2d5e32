"""The online tracker with all of the paper's modules: milliseconds per frame, localiser excluded.

A ``crowdtrack sim`` clip (``dronecrowd-like``, 1920 x 1080, its crowd raised to 300 people) is
rendered and localised by the shipped DOT-lite first (not timed: its points and 16-channel feature
maps are the tracker's input). Then, per frame and timed: CMC on the image (corners away from the
detections), and the tracker step with the warp, the crop classifier (shipped weights) and the
correlation filters on the features (``crowdtrack`` preset plus ``classify`` and ``ddcf``).
Printed: the median and mean ms per frame of each part and of both, the frames per second, and
how many filters and classified crops a frame held on average. One thread for OpenCV and torch.

Usage::

    python benchmarks/online_speed.py [--frames 60] [--people 300] [--seed 7]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import cv2
import numpy as np
import torch

from crowdtrack.io.weights import load_classifier, load_localiser
from crowdtrack.sim.clip import plan
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer
from crowdtrack.track.cmc import CameraMotionEstimator
from crowdtrack.track.config import preset
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--people", type=int, default=300)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    config, base = load_preset("dronecrowd-like")
    config = replace(config, frames=args.frames, crowd=replace(config.crowd, people=args.people))
    flight, crowd, scene = plan(config, args.seed, base)
    intr = config.camera.intrinsics
    renderer = Renderer(scene, intr, config.look, config.imaging, seed=args.seed)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(args.seed))
    localiser = load_localiser()
    frames = []
    for f in range(args.frames):
        here = crowd.present[f]
        ids = crowd.ids[f][here]
        image = renderer.render(flight.at(f), crowd.xy[f][here], crowd.heading[f][here], crowd.moving[f][here],
                                Appearance(looks.hair[ids], looks.clothes[ids], looks.phase[ids]), f,
                                flight.at(f - 1) if f else None)[0]
        points, features = localiser(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        frames.append((image, points, features))
    tracker = Tracker(replace(preset("crowdtrack"), classify=True, ddcf=True), classifier=load_classifier())
    cmc = CameraMotionEstimator()
    cmc_ms, step_ms, filters, detections = [], [], [], []
    for f, (image, points, features) in enumerate(frames, start=1):
        t0 = time.perf_counter()
        motion = cmc.update(image, exclude=points[:, :2])
        t1 = time.perf_counter()
        tracker.step(FrameContext.from_localiser(f, image, points, features, float(flight.alt_m[f - 1]),
                                   motion.warp if motion.ok else None))
        t2 = time.perf_counter()
        cmc_ms.append((t1 - t0) * 1e3)
        step_ms.append((t2 - t1) * 1e3)
        filters.append(len(tracker.filters))
        detections.append(len(points))
    total = np.add(cmc_ms, step_ms)[1:]  # the first frame has no previous one
    print(f"{args.frames} frames of {intr.width} x {intr.height}, {np.mean(detections):.0f} detections and "
          f"{np.mean(filters):.1f} active filters a frame, {int(tracker.next_id) - 1} people confirmed")
    print("| part | median ms | mean ms |")
    print("|---|---|---|")
    for name, ms in (("CMC", cmc_ms[1:]), ("tracker step (CLS, DDCF)", step_ms[1:]), ("both", total)):
        print(f"| {name} | {np.median(ms):.1f} | {np.mean(ms):.1f} |")
    print(f"\n{1e3 / np.mean(total):.0f} frames per second (mean)")


if __name__ == "__main__":
    main()
