"""Why a held-out domain is hard: the localiser on the domain with one of its settings undone at a time.

Usage::

    python benchmarks/localise_domain_factors.py [--domain tilt-65-dark] [--frames 4] [--weights W]
                                                 [--thresholds 0.2,0.05] [--json OUT]

A domain of ``localise_domains.py`` is beyond the training spread in several ways at once (for
``tilt-65-dark``: the tilt, dark ground, dark clothes, strong shadows, noise and blur). To see which
of them costs the accuracy, the same flight (same seed, so the same people on the same ground) is
rendered as the domain is and then with one setting put back to an easy value: clothes of any
colour, no shadows, the camera straight down, a clean sensor, light ground. Each rendering is
localised at each peak threshold of ``--thresholds`` (the paper's 0.2 is the localiser's default;
a lower one keeps the doubtful peaks, so L-AP also ranks people the default drops) and scored by
L-mAP and L-AP at 10 and 25 px (people under canopies left out, as in ``localise_domains.py``).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from localise_domains import _WALK, DOMAINS, domain_config, score_clip  # noqa: E402

from crowdtrack.io.weights import load_localiser  # noqa: E402
from crowdtrack.metrics.localisation import localisation_ap  # noqa: E402
from crowdtrack.sim.clip import simulate_clip  # noqa: E402

#: One setting undone each: (name, the sections of the domain's settings it replaces).
FACTORS: list[tuple[str, dict]] = [
    ("as the domain is", {}),
    ("clothes of any colour (no dark clothes)", {"look": {"dark_clothes": 0.0}}),
    ("no shadows", {"look": {"shadow_strength": 0.0}}),
    ("camera straight down", {"flight": {"gimbal_pitch_deg": -90.0}}),
    ("clean sensor (no noise, blur, drift)",
     {"imaging": {"noise_std": 0.0, "motion_blur": 0.0, "exposure_drift": 0.0}}),
    ("light ground", {"scene": {"dark_ground": 0.0}}),
]


def undo(settings: dict, change: dict) -> dict:
    """The domain's settings with the keys of ``change`` replaced (section by section)."""
    out = copy.deepcopy(settings)
    for section, values in change.items():
        out.setdefault(section, {}).update(values)
    if "flight" in change:
        out["flight"].setdefault("segments", _WALK)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="tilt-65-dark", choices=list(DOMAINS))
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--thresholds", default="0.2,0.05")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    settings, seed = DOMAINS[args.domain]
    thresholds = [float(t) for t in args.thresholds.split(",")]
    localisers = {t: load_localiser(args.weights, threshold=t) for t in thresholds}
    results = []
    print("| rendering | threshold | L-mAP | L-AP@10 | L-AP@25 | GT points |\n|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, change) in enumerate(FACTORS):
            DOMAINS["_factor"] = (undo(settings, change), seed)
            folder = simulate_clip(domain_config("_factor", args.frames), seed, Path(tmp) / str(k))
            for t, localiser in localisers.items():
                parts = score_clip(localiser, folder, "_factor", seed * 10000)
                r = localisation_ap(*(np.concatenate(p) for p in parts))
                row = {"rendering": name, "threshold": t, "L-mAP": float(np.mean(r.ap)),
                       "L-AP@10": float(r.at(10.0)), "L-AP@25": float(r.at(25.0)), "gt": int(r.num_gt)}
                results.append(row)
                print(f"| {name} | {t:g} | {row['L-mAP']:.1f} | {row['L-AP@10']:.1f} | {row['L-AP@25']:.1f} "
                      f"| {row['gt']} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps({"domain": args.domain, "rows": results}, indent=1))


if __name__ == "__main__":
    main()
