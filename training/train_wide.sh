#!/usr/bin/env bash
# The shipped DOT-lite weights since 0.2.0: the earlier shipped weights (commit 5c4f649, from
# make_localiser_data.sh) fine-tuned on their own training clips plus 160 domain-randomised clips
# (make_wide_data.py), validated on both sets' validation clips, with the wide augmentation.
# Usage: bash training/train_wide.sh OUT_DIR INIT_WEIGHTS
#   INIT_WEIGHTS: the earlier weights, e.g. git show 5c4f649:crowdtrack/localise/weights/dot-lite.pt > prev.pt
# On the 2-core development machine: about 1 h 45 min of training beside other jobs.
set -euo pipefail
out=${1:?usage: train_wide.sh OUT_DIR INIT_WEIGHTS}
init=${2:?usage: train_wide.sh OUT_DIR INIT_WEIGHTS}
here=$(cd "$(dirname "$0")" && pwd)
bash "$here/make_localiser_data.sh" "$out/orig"
python "$here/make_wide_data.py" "$out/wide"
mkdir -p "$out/all/train" "$out/all/val"
for split in train val; do
  for clip in "$out/orig/$split"/* "$out/wide/$split"/*; do
    ln -sfn "$clip" "$out/all/$split/$(basename "$(dirname "$(dirname "$clip")")")-$(basename "$clip")"
  done
done
crowdtrack train localiser --data "$out/all/train" --val "$out/all/val" --out "$out/run" --init "$init" \
  --epochs 12 --steps 150 --lr 1e-3 --seed 0
