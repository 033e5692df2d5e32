"""Fine-tuning the shipped localiser on a few frames of a new domain, as a user would.

Usage::

    python benchmarks/localise_finetune.py [--domain tilt-65-dark] [--frames 10] [--steps 50] [--epochs 4]
                                           [--init shipped] [--augment wide|classic] [--threshold 0.2]
                                           [--json OUT]

One held-out domain of ``localise_domains.py`` stands for a user's footage: ``--frames`` frames of
one flight (the domain's seed + 100, a flight no evaluation uses) are the "annotated" frames (the
simulator's exact points stand in for the clicks of ``crowdtrack annotate``), and
``crowdtrack train localiser --data ... --init shipped`` fine-tunes on them with its defaults for
fine-tuning, timed. Both the starting weights and the fine-tuned ones are then scored on other
flights of the same domain (the domain's own seed and seed + 1, 10 frames each, the video's
decoded frames), so the score is on frames and people the fine-tuning never saw.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from localise_domains import DOMAINS, domain_config, score_clip  # noqa: E402

from crowdtrack.io.weights import load_localiser  # noqa: E402
from crowdtrack.metrics.localisation import localisation_ap  # noqa: E402
from crowdtrack.sim.clip import simulate_clip  # noqa: E402


def score(weights: Path | None, clips: list[tuple[Path, int]], name: str, threshold: float
          ) -> tuple[float, float]:
    """(L-mAP, L-AP@10) of ``weights`` (None: shipped) over ``clips``, peaks above ``threshold``."""
    localiser = load_localiser(weights, threshold=threshold)
    parts: list[list[np.ndarray]] = [[], [], [], [], []]
    for folder, seed in clips:
        for k, p in enumerate(score_clip(localiser, folder, name, seed * 10000)):
            parts[k].extend(p)
    r = localisation_ap(*(np.concatenate(p) for p in parts))
    return float(np.mean(r.ap)), float(r.at(10.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="tilt-65-dark", choices=list(DOMAINS))
    parser.add_argument("--frames", type=int, default=10, help="annotated frames to fine-tune on")
    parser.add_argument("--steps", type=int, default=None, help="optimiser steps per epoch (default: the CLI's)")
    parser.add_argument("--epochs", type=int, default=None, help="epochs (default: the CLI's)")
    parser.add_argument("--init", default="shipped")
    parser.add_argument("--threshold", type=float, default=0.2,
                        help="peak threshold the weights are scored at (the localiser's default, the paper's 0.2)")
    parser.add_argument("--augment", default=None, help="the CLI's --augment (default: the CLI's)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    name, (_, seed) = args.domain, DOMAINS[args.domain]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        data = root / "annotated"
        simulate_clip(domain_config(name, args.frames), seed + 100, data, images=True)
        evaluation = [(simulate_clip(domain_config(name, 10), s, root / f"eval-{s}"), s) for s in (seed, seed + 1)]
        command = [sys.executable, "-c", "from crowdtrack.cli.app import app; app()", "train", "localiser",
                   "--data", str(data), "--out", str(root / "tuned"), "--init", args.init]
        command += ["--steps", str(args.steps)] * (args.steps is not None)
        command += ["--epochs", str(args.epochs)] * (args.epochs is not None)
        command += ["--augment", str(args.augment)] * (args.augment is not None)
        t0 = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - t0
        start = None if args.init == "shipped" else Path(args.init)
        before = score(start, evaluation, name, args.threshold)
        after = score(root / "tuned" / "best.pt", evaluation, name, args.threshold)
    keys = ("L-mAP", "L-AP@10")
    result = {"domain": name, "frames": args.frames, "train_s": seconds, "threshold": args.threshold,
              "before": dict(zip(keys, before, strict=True)), "after": dict(zip(keys, after, strict=True))}
    print(f"| domain | annotated frames | fine-tuning | L-mAP before -> after | L-AP@10 before -> after |\n"
          f"|---|---|---|---|---|\n| {name} | {args.frames} | {seconds / 60:.1f} min "
          f"| {before[0]:.1f} -> {after[0]:.1f} | {before[1]:.1f} -> {after[1]:.1f} |")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
