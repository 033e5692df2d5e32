"""Score a folder of tracker output with the paper's metrics.

Usage: python examples/evaluate_predictions.py [GT_DIR PRED_DIR]

GT_DIR holds MOTChallenge sequences (``<seq>/gt/gt.txt``, ``<seq>/seqinfo.ini``), PRED_DIR one
``<seq>.txt`` per sequence. Without arguments the built-in sample of real ground truth is scored
against tracker-like predictions derived from it (``crowdtrack perturb``).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import crowdtrack as ct


def main() -> None:
    if len(sys.argv) == 3:
        gt, pred = Path(sys.argv[1]), Path(sys.argv[2])
    else:
        work = Path(tempfile.mkdtemp(prefix="crowdtrack-example-"))
        gt, pred = work / "gt", work / "pred"
        subprocess.run(["crowdtrack", "sample", str(gt)], check=True, capture_output=True)
        subprocess.run(["crowdtrack", "perturb", "--gt", str(gt), "--out", str(pred), "--seed", "1"], check=True,
                       capture_output=True)
    results = ct.evaluate(gt, pred)
    summary = results.summary()
    print(f"{len(results.sequences)} sequences: HOTA {summary['HOTA']:.3f}, T-mAP {summary['T-mAP']:.1f}, "
          f"ID switches {summary['IDSW']}, Tr-nMAE {summary['Tr-nMAE']:.3f}")
    for seq in results.sequences:
        print(f"  {seq.name}: HOTA {seq.hota.hota0:.3f}, {seq.ids} tracks for {seq.gt_ids} people")


if __name__ == "__main__":
    main()
