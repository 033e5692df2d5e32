"""Memory over a long run: the whole online system on a 20,000-frame synthetic stream.

A ``crowdtrack sim`` clip (``tiny``, 320 x 180, a moving drone over 40 people; 200 frames) is
rendered once and played forwards and backwards again and again as one long source, so the
people walk back and forth and the camera comes and goes; ``crowdtrack.jobs._online.run`` tracks it
with every module (DOT-lite, CMC, CLS, DDCF) into a temporary folder. The resident memory of the
process is read every ``--every`` frames (``/proc/self/status``, VmRSS): it must stay flat, since
the tracker keeps only its tracks, the lost ids of the last ``relink_frames`` frames, the previous
feature map and the trails of the annotated video.

Usage::

    python benchmarks/long_run.py [--frames 20000] [--every 2000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from crowdtrack.io.source import FrameSource, open_source
from crowdtrack.io.weights import load_classifier, load_localiser
from crowdtrack.jobs._online import OnlineProgress, Settings, run
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset


def rss_mb(pid: int | str = "self") -> float:
    """Resident memory of a process (this one by default), MB; NaN when it cannot be read (it has ended)."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return float("nan")
    for line in lines:
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--every", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        config, base = load_preset("tiny")
        clip = simulate_clip(replace(config, frames=200), 5, Path(tmp), base)
        frames = [rgb for _, rgb in open_source(clip / "tiny.mp4")]
        loop = frames + frames[::-1]

        def stream() -> Iterator[np.ndarray]:
            for i in range(args.frames):
                yield loop[i % len(loop)]

        readings: list[tuple[int, float, float]] = []
        started = time.perf_counter()

        def progress(at: OnlineProgress) -> None:
            if at.frame % args.every == 0 or at.frame == 1:
                readings.append((at.frame, rss_mb(), time.perf_counter() - started))

        source = FrameSource("long", 25.0, args.frames, _frames=stream())
        summary = run(source, Path(tmp) / "out", Settings(video=True), load_localiser(),
                      load_classifier(), progress=progress)
    print(f"{summary['frames']} frames, {summary['unique_count']} ids, {summary['fps']:.0f} fps")
    print("| frame | resident memory, MB | seconds |")
    print("|---|---|---|")
    for frame, mb, s in readings:
        print(f"| {frame} | {mb:.0f} | {s:.0f} |")


if __name__ == "__main__":
    main()
