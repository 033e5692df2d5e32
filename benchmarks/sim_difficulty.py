"""Simulator difficulty: L-AP@10 of a simple blob detector as the simulator's difficulty knobs change.

Usage::

    python benchmarks/sim_difficulty.py [--preset dronecrowd-like] [--frames 10] [--width 1920] [--seed 0] [--keep DIR]

Renders short clips of the ``dronecrowd-like`` preset (as shipped, then one knob at a time: low
contrast, clutter, sensor noise, altitude, density) into a temporary folder, runs a
difference-of-Gaussians peak finder on the decoded frames and scores it with the DroneCrowd
localisation AP at 10 px. The detector learns nothing and never looks at the ground truth; its
scales come from the camera (px per metre at the flight's altitude) and its parameters are fixed
once for every setting. People hidden under canopies (ground-truth confidence 0) are left out of
the ground truth, and detections within 10 px of them are dropped.

``--width`` renders a smaller camera with the same field of view (960: half the px per metre of
the 1920 x 1080 preset, so a person is about 3.5 px at 100 m and the 10 px tolerance is 1.4 m on
the ground instead of 0.7 m). Prints a markdown table: knob, setting, L-AP@10, ground-truth points,
detections, and the run time.

Note that AP depends on density by itself: the background peaks per frame stay about the same, so
more people give higher precision at the same recall.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from crowdtrack.io.video import read_frames
from crowdtrack.metrics.localisation import localisation_ap
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import SimConfig, load_preset

#: A person seen from above is about this wide, m.
PERSON_M = 0.5
#: DoG inner sigma as a share of the person's width in px (a blob of diameter d responds best near d / 2.8).
SIGMA_PER_WIDTH = 0.35
#: Outer sigma / inner sigma.
SIGMA_RATIO = 1.6
#: Smallest inner sigma, px (below this the blur is no blur).
MIN_SIGMA = 0.6
#: Peaks weaker than this |DoG| (grey levels) are not reported.
THRESHOLD = 1.0
#: Detections this close to a hidden person (px) are dropped, as the person is not in the ground truth.
HIDDEN_RADIUS = 10.0


@dataclass(frozen=True, slots=True)
class Row:
    """One line of the table."""

    knob: str
    setting: str
    lap10: float
    num_gt: int
    num_det: int


def dog_peaks(rgb: np.ndarray, px_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Difference-of-Gaussians blob peaks of one RGB frame: (N, 2) x/y px (pixel centres) and (N,) |DoG|."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    width_px = PERSON_M * px_per_m
    s1 = max(MIN_SIGMA, SIGMA_PER_WIDTH * width_px)
    s2 = SIGMA_RATIO * s1
    response = np.abs(cv2.GaussianBlur(grey, (0, 0), s1) - cv2.GaussianBlur(grey, (0, 0), s2))
    window = max(3, int(round(width_px)) | 1)  # odd, about a person wide
    local_max = cv2.dilate(response, cv2.getStructuringElement(cv2.MORPH_RECT, (window, window)))
    rows, cols = np.nonzero((response >= local_max) & (response > THRESHOLD))
    return np.column_stack([cols + 0.5, rows + 0.5]), response[rows, cols]


def drop_near_hidden(xy: np.ndarray, conf: np.ndarray, hidden: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The detections farther than ``HIDDEN_RADIUS`` from every hidden person (neither hit nor miss)."""
    if len(hidden) and len(xy):
        keep = ((xy[:, None, :] - hidden[None, :, :]) ** 2).sum(axis=2).min(axis=1) > HIDDEN_RADIUS**2
        return xy[keep], conf[keep]
    return xy, conf


def read_gt(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MOT ground truth: frame (N,), person points (N, 2) and visible (N,) bool."""
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    if rows.size == 0:
        return np.zeros(0, int), np.zeros((0, 2)), np.zeros(0, bool)
    return rows[:, 0].astype(int), rows[:, 2:4] + 10.0, rows[:, 6] > 0


def evaluate(config: SimConfig, seed: int, out_dir: Path, knob: str, setting: str) -> Row:
    """Render ``config``, detect, score."""
    folder = simulate_clip(config, seed, out_dir)
    px_per_m = config.camera.intrinsics.fx / config.flight.altitude_m
    gt_frame, gt_xy, visible = read_gt(folder / "gt" / "gt.txt")
    det_frame, det_xy, det_conf = [], [], []
    for f, rgb in enumerate(read_frames(folder / f"{config.name}.mp4"), start=1):
        xy, conf = drop_near_hidden(*dog_peaks(rgb, px_per_m), gt_xy[(gt_frame == f) & ~visible])
        det_frame.append(np.full(len(xy), f))
        det_xy.append(xy)
        det_conf.append(conf)
    result = localisation_ap(gt_frame[visible], gt_xy[visible], np.concatenate(det_frame), np.concatenate(det_xy),
                             np.concatenate(det_conf).astype(np.float64))
    return Row(knob, setting, result.at(10.0), result.num_gt, result.num_detections)


def settings(base: SimConfig) -> list[tuple[str, str, SimConfig]]:
    """The baseline, then each knob swept on its own."""
    out: list[tuple[str, str, SimConfig]] = [("baseline", "preset as shipped", base)]
    for v in (0.0, 0.5, 1.0):
        out.append(("low contrast", f"dark_clothes = dark_ground = {v:g}",
                    replace(base, look=replace(base.look, dark_clothes=v), scene=replace(base.scene, dark_ground=v))))
    for v in (0.0, 0.3, 1.0):
        out.append(("clutter", f"clutter_per_100m2 = {v:g}", replace(base, scene=replace(base.scene,
                                                                                      clutter_per_100m2=v))))
    for v in (0.0, 3.0, 10.0):
        out.append(("sensor noise", f"noise_std = {v:g}", replace(base, imaging=replace(base.imaging, noise_std=v))))
    for v in (50.0, 100.0, 150.0):
        out.append(("altitude", f"altitude_m = {v:g}", replace(base, flight=replace(base.flight, altitude_m=v))))
    for n in (50, 200, 600):
        out.append(("density", f"people = {n}", replace(base, crowd=replace(base.crowd, people=n))))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="dronecrowd-like")
    parser.add_argument("--frames", type=int, default=10, help="frames per clip")
    parser.add_argument("--width", type=int, default=1920, help="image width (height keeps 16:9; same field of view)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", type=Path, default=None, help="write the clips here instead of a temporary folder")
    args = parser.parse_args()
    base, _ = load_preset(args.preset)
    height = 2 * round(args.width * base.camera.height / base.camera.width / 2)
    base = replace(base, frames=args.frames, camera=replace(base.camera, width=args.width, height=height))
    t0 = time.perf_counter()
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = args.keep or Path(tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        for i, (knob, setting, config) in enumerate(settings(base)):
            config = replace(config, name=f"s{i:02d}")
            rows.append(evaluate(config, args.seed, out_dir, knob, setting))
    px_per_m = base.camera.intrinsics.fx / base.flight.altitude_m
    print(f"{args.preset}, {args.width} x {height}, {args.frames} frames per clip, seed {args.seed}; "
          f"at {base.flight.altitude_m:g} m: {px_per_m:.1f} px/m, a person ~{PERSON_M * px_per_m:.1f} px\n")
    print("| knob | setting | L-AP@10 | GT points | detections |")
    print("|---|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r.knob} | {r.setting} | {r.lap10:.1f} | {r.num_gt} | {r.num_det} |")
    print(f"\n{len(rows)} clips in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
