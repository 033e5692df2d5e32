"""DOT-lite on held-out ``crowdtrack sim`` sequences, per preset and altitude band, beside the simple blob detector.

Usage::

    python benchmarks/localise_eval.py [--weights W] [--frames 20] [--flight-stride 10]

Renders clips whose seeds (950 and up) no training, validation or test uses, of the
``dronecrowd-like`` (100 m) and ``upcount-like`` (moving) presets and of the two extra training
presets in ``training/`` (50 m, 140 m); localises the decoded frames (``--frames`` of each; the
upcount-like clips are rendered whole, 400 frames climbing from 40 to 96 m and back to 66 m, and
every ``--flight-stride``-th frame is scored, also per altitude band from the clip's telemetry);
scores L-mAP and L-AP@10 (people under canopies left out, with the detections within 10 px of
them), and the same for the difference-of-Gaussians detector of ``sim_difficulty.py``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from sim_difficulty import dog_peaks, drop_near_hidden, read_gt  # noqa: E402

from crowdtrack.io.video import read_frames  # noqa: E402
from crowdtrack.io.weights import load_localiser  # noqa: E402
from crowdtrack.metrics.localisation import localisation_ap  # noqa: E402
from crowdtrack.sim.clip import simulate_clip  # noqa: E402
from crowdtrack.sim.config import load_preset  # noqa: E402

TRAINING = Path(__file__).parents[1] / "training"
CLIPS = [("dronecrowd-like", "dronecrowd-like", 950), ("dronecrowd-like", "dronecrowd-like", 951),
         ("upcount-like", "upcount-like", 952), ("upcount-like", "upcount-like", 953),
         ("50 m", str(TRAINING / "dronecrowd-50m.yaml"), 954), ("140 m", str(TRAINING / "dronecrowd-140m.yaml"), 955)]


def _band(alt: float) -> str:
    return "below 60 m" if alt < 60 else ("60-80 m" if alt < 80 else "80 m and up")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--flight-stride", type=int, default=10)
    args = parser.parse_args()
    localiser = load_localiser(args.weights)
    scores: dict[str, dict[str, list]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, preset, seed in CLIPS:
            config, base = load_preset(preset)
            moving = label == "upcount-like"
            stride = args.flight_stride if moving else 1
            config = replace(config, frames=config.frames if moving else args.frames, name=f"held-out-{seed}")
            folder = simulate_clip(config, seed, Path(tmp), base)
            gt_frame, gt_xy, visible = read_gt(folder / "gt" / "gt.txt")
            altitude = np.loadtxt(folder / "telemetry.csv", delimiter=",", skiprows=1, ndmin=2)[:, 4]
            for f, rgb in enumerate(read_frames(folder / f"{config.name}.mp4"), start=1):
                if (f - 1) % stride:
                    continue
                alt = float(altitude[f - 1])
                hidden = gt_xy[(gt_frame == f) & ~visible]
                found, _ = localiser(np.ascontiguousarray(rgb[..., ::-1]))
                px_per_m = config.camera.intrinsics.fx / alt
                groups = [label] + ([f"upcount-like {_band(alt)}"] if moving else [])
                for name, (xy, conf) in (("DOT-lite", (found[:, :2], found[:, 2])), ("DoG", dog_peaks(rgb, px_per_m))):
                    xy, conf = drop_near_hidden(xy, conf, hidden)
                    key = seed * 10000 + f
                    keep = (gt_frame == f) & visible
                    for group in groups:
                        entry = scores.setdefault(group, {}).setdefault(name, [[], [], [], [], []])
                        for k, v in enumerate((np.full(keep.sum(), key), gt_xy[keep], np.full(len(xy), key), xy,
                                               conf.astype(np.float64))):
                            entry[k].append(v)
    print("| clips | detector | L-mAP | L-AP@10 | GT points |\n|---|---|---|---|---|")
    for label, by_detector in scores.items():
        for name, parts in by_detector.items():
            r = localisation_ap(*(np.concatenate(p) for p in parts))
            print(f"| {label} | {name} | {np.mean(r.ap):.1f} | {r.at(10.0):.1f} | {r.num_gt} |")


if __name__ == "__main__":
    main()
