#!/usr/bin/env bash
# The shipped crop-classifier weights (crowdtrack/track/weights/cls-sim.pt): crowdtrack sim clips of
# dronecrowd-like (hovering, 100 m) and upcount-like (moving, 25-60 m), seeds 500-501 to train and 502
# to validate (none used by any test or benchmark), 100 frames each, then the paper's training with
# the simulator's clutter as hard negatives. Usage: bash training/make_classifier.sh OUT_DIR [WEIGHTS]
set -euo pipefail
out=${1:?usage: make_classifier.sh OUT_DIR [WEIGHTS]}
weights=${2:-$out/cls-sim.pt}
for preset in dronecrowd-like upcount-like; do
  for seed in 500 501; do
    crowdtrack sim --preset "$preset" --frames 100 --seed "$seed" --name "$preset-$seed" --out "$out/train" --images
  done
  crowdtrack sim --preset "$preset" --frames 100 --seed 502 --name "$preset-502" --out "$out/val" --images
done
crowdtrack train classifier --data "$out/train" --val "$out/val" --out "$weights" --epochs 10 --json "$out/accuracy.json"
