"""Training clips over a wide spread of simulated conditions, for localiser weights that hold off the
simulator's default look (domain randomisation).

Usage: python training/make_wide_data.py OUT_DIR [--clips 160] [--val 8] [--frames 8] [--jobs 2]

Each clip is a ``crowdtrack sim`` flight with its settings drawn at random (seed 20000 + i for
training, 29000 + i for validation; none is used by a test or benchmark): altitude 30-150 m
(log-uniform), gimbal pitch -90 to -50 degrees, any heading, the drone still or moving and turning,
80-500 people standing or walking in 1-4 clusters, ground from light to dark, clothes and shadows
from none to most, sensor noise 0-8 grey levels, motion blur, exposure drift and vignetting. The
training itself adds what the renderer does not draw (compression, haze, colour casts, gamma,
rotations, scale jitter: ``crowdtrack.localise.train``). Writes ``OUT_DIR/train/<clip>/`` and
``OUT_DIR/val/<clip>/`` in the MOT training layout, and ``OUT_DIR/settings.json``: every clip's draw.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from crowdtrack.config import load
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import SimConfig


def draw(seed: int, frames: int) -> dict:
    """One clip's simulator settings, drawn from the training spread."""
    rng = np.random.default_rng(seed)
    u = rng.uniform
    moving = rng.random() < 0.6
    segments = ([{"duration_s": frames / 25.0 + 1.0, "velocity_mps": [float(u(-4, 4)), float(u(-4, 4))],
                  "yaw_rate_dps": float(u(-10, 10)), "climb_mps": float(u(-1, 1))}] if moving else [])
    nadir = rng.random() < 0.45
    return {
        "name": f"wide-{seed}", "frames": frames,
        "camera": {"width": 1920, "height": 1080, "hfov_deg": float(u(55, 84))},
        "flight": {"altitude_m": float(math.exp(u(math.log(30.0), math.log(150.0)))),
                   "gimbal_pitch_deg": float(u(-90, -80) if nadir else u(-80, -50)),
                   "heading_deg": float(u(0, 360)), "segments": segments},
        "crowd": {"people": int(rng.integers(80, 501)), "standing_fraction": float(u(0.0, 0.6)),
                  "clusters": int(rng.integers(1, 5))},
        "scene": {"clutter_per_100m2": float(u(0.1, 1.0)), "occluder_fraction": float(u(0.0, 0.07)),
                  "dark_ground": float(u(0.0, 0.85) ** 1.3), "water": bool(rng.random() < 0.5),
                  "roofs": bool(rng.random() < 0.5)},
        "look": {"dark_clothes": float(u(0.0, 0.8)), "shadow_strength": float(u(0.0, 0.8))},
        "imaging": {"noise_std": float(u(0.0, 8.0)), "motion_blur": float(u(0.0, 1.2)),
                    "exposure_drift": float(u(0.0, 0.25)), "vignetting": float(u(0.0, 0.45))},
    }


def render(task: tuple[dict, int, str]) -> str:
    settings, seed, out = task
    config = load(SimConfig, settings, settings["name"])
    return str(simulate_clip(config, seed, Path(out), images=True, preset="wide"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--clips", type=int, default=160)
    parser.add_argument("--val", type=int, default=8)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    tasks = [(draw(20000 + i, args.frames), 20000 + i, str(args.out / "train")) for i in range(args.clips)]
    tasks += [(draw(29000 + i, args.frames), 29000 + i, str(args.out / "val")) for i in range(args.val)]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "settings.json").write_text(json.dumps({t[0]["name"]: t[0] for t in tasks}, indent=1))
    todo = [t for t in tasks if not (Path(t[2]) / t[0]["name"] / "gt" / "gt.txt").exists()]
    with ProcessPoolExecutor(args.jobs) as pool:
        for k, folder in enumerate(pool.map(render, todo), start=1):
            print(f"{k}/{len(todo)} {folder}", flush=True)


if __name__ == "__main__":
    main()
