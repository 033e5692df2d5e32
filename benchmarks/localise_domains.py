"""The localiser off its training domain: held-out simulated flights unlike the training clips.

Usage::

    python benchmarks/localise_domains.py [--weights W] [--threshold 0.2] [--frames 10]
                                          [--domains tilt-65-dark,...] [--json OUT]

Each domain is a ``crowdtrack sim`` configuration beyond the spread the shipped weights were trained
on in one or more ways (a tilted camera, light, ground, noise, blur, compression, altitude), rendered
with seeds that no training clip uses (7000 and up); the video's decoded frames are localised and
scored by L-mAP and L-AP@10 (people under canopies left out, with the detections within 10 px of
them, as ``localise_eval.py`` does). ``tilt-65-dark`` is the flight of the trial that showed the
problem: the camera tilted to -65 degrees at 70 m, darker ground and clothes, stronger shadows,
sensor noise 7, motion blur and exposure drift.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from sim_difficulty import drop_near_hidden, read_gt  # noqa: E402

from crowdtrack.config import load  # noqa: E402
from crowdtrack.io.video import read_frames  # noqa: E402
from crowdtrack.io.weights import load_localiser  # noqa: E402
from crowdtrack.metrics.localisation import localisation_ap  # noqa: E402
from crowdtrack.sim.clip import simulate_clip  # noqa: E402
from crowdtrack.sim.config import SimConfig  # noqa: E402

_CAMERA = {"width": 1920, "height": 1080, "hfov_deg": 69.0}
_WALK = [{"duration_s": 2.0, "velocity_mps": [2.0, 1.0], "yaw_rate_dps": 5.0}]

#: Held-out domains: (settings of SimConfig, seed).
DOMAINS: dict[str, tuple[dict, int]] = {
    "tilt-65-dark": ({"flight": {"altitude_m": 70.0, "gimbal_pitch_deg": -65.0, "segments": _WALK},
                      "crowd": {"people": 300, "standing_fraction": 0.3, "clusters": 2},
                      "scene": {"clutter_per_100m2": 0.5, "occluder_fraction": 0.04, "dark_ground": 0.7},
                      "look": {"dark_clothes": 0.7, "shadow_strength": 0.7},
                      "imaging": {"noise_std": 7.0, "motion_blur": 1.0, "exposure_drift": 0.2}}, 7001),
    "tilt-45-bright": ({"flight": {"altitude_m": 60.0, "gimbal_pitch_deg": -45.0, "segments": _WALK},
                        "crowd": {"people": 400, "standing_fraction": 0.4, "clusters": 3},
                        "scene": {"clutter_per_100m2": 0.4, "occluder_fraction": 0.03},
                        "look": {"dark_clothes": 0.05, "shadow_strength": 0.9},
                        "imaging": {"noise_std": 2.0, "motion_blur": 0.3, "exposure_drift": 0.25,
                                    "vignetting": 0.5}}, 7002),
    "high-150m-noisy": ({"flight": {"altitude_m": 150.0, "gimbal_pitch_deg": -85.0},
                         "crowd": {"people": 700, "standing_fraction": 0.5, "clusters": 4},
                         "scene": {"clutter_per_100m2": 0.8, "occluder_fraction": 0.05, "dark_ground": 0.4},
                         "imaging": {"noise_std": 10.0, "motion_blur": 0.2}}, 7003),
    "low-35m-blur": ({"flight": {"altitude_m": 35.0, "gimbal_pitch_deg": -80.0,
                                 "segments": [{"duration_s": 2.0, "velocity_mps": [3.0, 0.0],
                                               "yaw_rate_dps": 8.0}]},
                      "crowd": {"people": 120, "standing_fraction": 0.2, "clusters": 1},
                      "scene": {"clutter_per_100m2": 0.6, "occluder_fraction": 0.06},
                      "imaging": {"noise_std": 5.0, "motion_blur": 1.5}}, 7004),
    "dusk-compressed": ({"flight": {"altitude_m": 90.0, "gimbal_pitch_deg": -75.0, "segments": _WALK},
                         "crowd": {"people": 350, "standing_fraction": 0.3, "clusters": 2},
                         "scene": {"clutter_per_100m2": 0.7, "occluder_fraction": 0.04, "dark_ground": 0.8},
                         "look": {"dark_clothes": 0.6, "shadow_strength": 0.2},
                         "imaging": {"noise_std": 6.0, "motion_blur": 0.8, "exposure_drift": 0.3},
                         "video_crf": 30}, 7005),
}


def domain_config(name: str, frames: int) -> SimConfig:
    """The simulator's configuration of held-out domain ``name``."""
    settings, _ = DOMAINS[name]
    config = load(SimConfig, {"name": name, "frames": frames, "camera": _CAMERA, **settings}, f"domain {name}")
    return replace(config, frames=frames)


def score_clip(localiser: object, folder: Path, name: str, key_base: int) -> list[list[np.ndarray]]:
    """(gt keys, gt points, detection keys, points, confidences) of every decoded frame of a clip."""
    gt_frame, gt_xy, visible = read_gt(folder / "gt" / "gt.txt")
    parts: list[list[np.ndarray]] = [[], [], [], [], []]
    for f, rgb in enumerate(read_frames(folder / f"{name}.mp4"), start=1):
        found, _ = localiser(np.ascontiguousarray(rgb[..., ::-1]))  # type: ignore[operator]
        xy, conf = drop_near_hidden(found[:, :2], found[:, 2], gt_xy[(gt_frame == f) & ~visible])
        keep = (gt_frame == f) & visible
        for k, v in enumerate((np.full(keep.sum(), key_base + f), gt_xy[keep], np.full(len(xy), key_base + f), xy,
                               conf.astype(np.float64))):
            parts[k].append(v)
    return parts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--threshold", type=float, default=0.2,
                        help="the localiser's peak threshold (its default, the paper's, is 0.2)")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--domains", default=",".join(DOMAINS))
    parser.add_argument("--seed-offset", type=int, default=0, help="added to every domain's seed")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    localiser = load_localiser(args.weights, threshold=args.threshold)
    results = {}
    print("| domain | L-mAP | L-AP@10 | GT points |\n|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.domains.split(","):
            seed = DOMAINS[name][1] + args.seed_offset
            folder = simulate_clip(domain_config(name, args.frames), seed, Path(tmp))
            parts = score_clip(localiser, folder, name, seed * 10000)
            r = localisation_ap(*(np.concatenate(p) for p in parts))
            results[name] = {"L-mAP": float(np.mean(r.ap)), "L-AP@10": float(r.at(10.0)), "gt": int(r.num_gt)}
            print(f"| {name} | {np.mean(r.ap):.1f} | {r.at(10.0):.1f} | {r.num_gt} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
