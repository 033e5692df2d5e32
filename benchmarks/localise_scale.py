"""What shrinking the frame costs the localiser: L-AP@10 (in the frame's own pixels) at several input
scales, against the width of the smallest person in view, on held-out clips.

Usage::

    python benchmarks/localise_scale.py VAL_DIR [--frames 6] [--scales 1,0.8,0.67,0.5]

``VAL_DIR`` holds MOT-layout clips with ``camera.json`` and ``telemetry.csv`` (``crowdtrack sim
--images``), e.g. the validation clips of ``training/make_localiser_data.sh`` and
``training/make_wide_data.py``. For each clip: the smallest person's width at the clip's highest
altitude (:func:`crowdtrack.localise.scale.smallest_person_px`), and L-AP@10 / L-mAP of the
shipped localiser at each scale (:class:`crowdtrack.localise.scale.ScaledLocaliser`), then the
loss against the whole frame by the width people had after shrinking. This is the measurement
behind ``MIN_PERSON_PX``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from crowdtrack.io.mot import read_mot
from crowdtrack.io.training_data import read_rgb
from crowdtrack.io.weights import load_localiser
from crowdtrack.localise.scale import ScaledLocaliser, smallest_person_px
from crowdtrack.metrics.localisation import localisation_ap


def clip_scores(clip: Path, localiser: object, scales: list[float], frames: int) -> tuple[float, dict]:
    camera = json.loads((clip / "camera.json").read_text())
    tel = np.genfromtxt(clip / "telemetry.csv", delimiter=",", names=True)
    vfov = 2 * math.degrees(math.atan(camera["height"] / 2 / camera["fy"]))
    person = smallest_person_px(camera["fx"], float(np.max(tel["alt_m"])), float(np.max(tel["gimbal_pitch_deg"])),
                                vfov)
    gt = read_mot(clip / "gt" / "gt.txt")
    visible = gt.conf > 0
    images = sorted((clip / "img1").iterdir())[:frames]
    bgr = [np.ascontiguousarray(read_rgb(p)[..., ::-1]) for p in images]
    scores = {}
    for scale in scales:
        scaled = ScaledLocaliser(localiser, scale)  # type: ignore[arg-type]
        gf, gx, df, dx, dc = [], [], [], [], []
        for path, frame in zip(images, bgr, strict=True):
            f = int(path.stem)
            found, _ = scaled(frame)
            m = visible & (gt.frame == f)
            gf.append(np.full(m.sum(), f))
            gx.append(gt.xy[m])
            df.append(np.full(len(found), f))
            dx.append(found[:, :2])
            dc.append(found[:, 2])
        r = localisation_ap(*(np.concatenate(a) for a in (gf, gx, df, dx, dc)))
        scores[scale] = (float(r.ap[list(r.distances).index(10.0)]), float(np.mean(r.ap)))
    return person, scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("val", type=Path)
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--scales", default="1,0.8,0.67,0.5")
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]
    localiser = load_localiser()
    losses: list[tuple[float, float]] = []  # (person px after shrinking, L-AP@10 lost)
    print("| clip | smallest person, px | " + " | ".join(f"x {s:g}" for s in scales) + " |")
    print("|---|---|" + "---|" * len(scales))
    for clip in sorted(p for p in args.val.iterdir() if (p / "img1").is_dir()):
        person, scores = clip_scores(clip, localiser, scales, args.frames)
        cells = " | ".join(f"{scores[s][0]:.1f} / {scores[s][1]:.1f}" for s in scales)
        print(f"| {clip.name} | {person:.1f} | {cells} |")
        whole = scores[1.0][0] if 1.0 in scores else None
        if whole is not None:
            losses += [(person * s, whole - scores[s][0]) for s in scales if s < 1.0]
    print("\nL-AP@10 lost against the whole frame, by the smallest person's width after shrinking:")
    for low, high in ((0, 6), (6, 9), (9, 12), (12, 15), (15, 100)):
        got = [loss for px, loss in losses if low <= px < high]
        if got:
            print(f"  {low}-{high} px: {len(got)} clip-scales, mean {np.mean(got):+.1f}, worst {max(got):+.1f}")


if __name__ == "__main__":
    main()
