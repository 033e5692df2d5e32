#!/usr/bin/env bash
# The training and validation data of the shipped DOT-lite weights: crowdtrack sim clips of several
# presets, altitudes and densities (seeds 100-111 train, 900-901 validate; none of them is used by
# any test or benchmark). Usage: bash training/make_localiser_data.sh OUT_DIR
set -euo pipefail
out=${1:?usage: make_localiser_data.sh OUT_DIR}
here=$(cd "$(dirname "$0")" && pwd)
i=0
for preset in dronecrowd-like upcount-like dense "$here/dronecrowd-50m.yaml" "$here/dronecrowd-140m.yaml" dronecrowd-like; do
  for seed in $((100 + 2 * i)) $((101 + 2 * i)); do
    crowdtrack sim --preset "$preset" --frames 20 --seed "$seed" --name "train-$seed" --out "$out/train" --images
  done
  i=$((i + 1))
done
crowdtrack sim --preset dronecrowd-like --frames 10 --seed 900 --name val-dronecrowd-like --out "$out/val" --images
crowdtrack sim --preset upcount-like --frames 10 --seed 901 --name val-upcount-like --out "$out/val" --images
