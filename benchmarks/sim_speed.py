"""Simulator speed: frames per second of rendering (and of rendering plus H.264 encoding).

Usage::

    python benchmarks/sim_speed.py [--preset dronecrowd-like] [--people 300] [--frames 60]

Prints the set-up time (flight, crowd, ground mosaic), then milliseconds per frame for rendering
alone and for encoding, wall and CPU time, one process.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from crowdtrack.io.video import VideoWriter
from crowdtrack.sim.clip import plan
from crowdtrack.sim.config import load_preset
from crowdtrack.sim.render import Appearance, Renderer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="dronecrowd-like")
    parser.add_argument("--people", type=int, default=300)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (1: one core)")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    config, base = load_preset(args.preset)
    config = replace(config, frames=args.frames, crowd=replace(config.crowd, people=args.people))
    t0, c0 = time.perf_counter(), time.process_time()
    flight, crowd, scene = plan(config, 0, base)
    intr = config.camera.intrinsics
    renderer = Renderer(scene, intr, config.look, config.imaging, seed=1)
    looks = Appearance.random(crowd.num_ids + 1, config.look, np.random.default_rng(0))
    print(f"set-up: {time.perf_counter() - t0:.2f} s wall, {time.process_time() - c0:.2f} s CPU "
          f"(mosaic {scene.image.shape[1]} x {scene.image.shape[0]} px at {scene.metres_per_px * 100:.1f} cm/px)")
    frames, render_s, render_cpu, encode_s = [], 0.0, 0.0, 0.0
    for f in range(config.frames):
        here = np.flatnonzero(crowd.present[f])
        ids = crowd.ids[f, here]
        t0, c0 = time.perf_counter(), time.process_time()
        image, _, _, _ = renderer.render(flight.at(f), crowd.xy[f, here], crowd.heading[f, here],
                                      crowd.moving[f, here], Appearance(looks.hair[ids], looks.clothes[ids],
                                                                         looks.phase[ids]), f,
                                      flight.at(f - 1) if f else None)
        render_s += time.perf_counter() - t0
        render_cpu += time.process_time() - c0
        frames.append(image)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with VideoWriter(Path(tmp) / "v.mp4", intr.width, intr.height, config.fps) as video:
            for image in frames:
                video.write(image)
        encode_s = time.perf_counter() - t0
    n = config.frames
    print(f"{intr.width} x {intr.height}, {args.people} people, {n} frames, {args.threads} OpenCV thread(s): "
          f"render {render_s / n * 1e3:.1f} ms/frame ({n / render_s:.1f} fps wall, {n / render_cpu:.1f} fps CPU); "
          f"H.264 encode {encode_s / n * 1e3:.1f} ms/frame; render + encode {n / (render_s + encode_s):.1f} fps")


if __name__ == "__main__":
    main()
