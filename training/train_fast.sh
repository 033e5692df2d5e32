#!/usr/bin/env bash
# The shipped dot-lite-fast.pt (--weights fast): the shipped DOT-lite cut to half its widths
# (prune_localiser.py), fine-tuned on the same clips as the shipped weights (train_wide.sh's
# OUT_DIR/all), in two runs: 8 epochs at a peak learning rate of 1e-3, then 24 more at 6e-4.
# Usage: bash training/train_fast.sh DATA_DIR OUT_DIR
#   DATA_DIR: train_wide.sh's OUT_DIR/all (train/ and val/)
# On the 2-core development machine: about 45 min.
set -euo pipefail
data=${1:?usage: train_fast.sh DATA_DIR OUT_DIR}
out=${2:?usage: train_fast.sh DATA_DIR OUT_DIR}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
python "$here/prune_localiser.py" "$out/pruned.pt"
crowdtrack train localiser --data "$data/train" --val "$data/val" --out "$out/run1" --init "$out/pruned.pt" \
  --epochs 8 --steps 100 --lr 1e-3 --seed 0
crowdtrack train localiser --data "$data/train" --val "$data/val" --out "$out/run2" --init "$out/run1/best.pt" \
  --epochs 24 --steps 100 --lr 6e-4 --seed 1
