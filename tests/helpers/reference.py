"""Run PyPI ``trackeval`` 1.3.0 with the paper's configuration (``metrics.md`` section 2)."""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import numpy as np


def run_trackeval(
    gt_dir: Path, pred_dir: Path, names: list[str], work: Path, cores: int = 1
) -> dict[str, dict[str, float]]:
    """Per-sequence HOTA(0), MOTA, MOTP, IDSW, IDF1, GT_IDs, IDs and the HOTA curve, from TrackEval.

    ``cores`` > 1 turns on TrackEval's own parallel mode (the paper ran it serially).
    """
    import trackeval

    root = work / f"te{cores}"
    gt_root = root / "gt" / "MOT17-test"
    tr_root = root / "trackers" / "MOT17-test" / "t" / "data"
    tr_root.mkdir(parents=True, exist_ok=True)
    for n in names:
        (gt_root / n / "gt").mkdir(parents=True, exist_ok=True)
        shutil.copy(gt_dir / n / "seqinfo.ini", gt_root / n / "seqinfo.ini")
        shutil.copy(gt_dir / n / "gt" / "gt.txt", gt_root / n / "gt" / "gt.txt")
        shutil.copy(pred_dir / f"{n}.txt", tr_root / f"{n}.txt")
    seqmap = root / "seqmap.txt"
    seqmap.write_text("name\n" + "\n".join(names) + "\n")
    eval_cfg = trackeval.Evaluator.get_default_eval_config()
    eval_cfg.update({"DISPLAY_LESS_PROGRESS": True, "PRINT_RESULTS": False, "OUTPUT_SUMMARY": False,
                     "OUTPUT_EMPTY_CLASSES": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False,
                     "PRINT_CONFIG": False, "USE_PARALLEL": cores > 1, "NUM_PARALLEL_CORES": cores,
                     "TIME_PROGRESS": False, "PRINT_ONLY_COMBINED": True})
    ds_cfg = trackeval.datasets.MotChallenge2DBox.get_default_dataset_config()
    ds_cfg.update({"GT_FOLDER": str(root / "gt"), "TRACKERS_FOLDER": str(root / "trackers"), "BENCHMARK": "MOT17",
                   "SPLIT_TO_EVAL": "test", "DO_PREPROC": False, "SEQMAP_FILE": str(seqmap), "PRINT_CONFIG": False,
                   "TRACKERS_TO_EVAL": ["t"]})
    metrics = [trackeval.metrics.HOTA({"THRESHOLD": 0.0, "PRINT_CONFIG": False}),
               trackeval.metrics.CLEAR({"THRESHOLD": 0.0, "PRINT_CONFIG": False}),
               trackeval.metrics.Identity({"THRESHOLD": 0.0, "PRINT_CONFIG": False})]
    with contextlib.redirect_stdout(io.StringIO()):
        res, _ = trackeval.Evaluator(eval_cfg).evaluate([trackeval.datasets.MotChallenge2DBox(ds_cfg)], metrics)
    out = {}
    for n in names:
        r = res["MotChallenge2DBox"]["t"][n]["pedestrian"]
        out[n] = {"HOTA(0)": float(r["HOTA"]["HOTA(0)"]), "HOTA": np.asarray(r["HOTA"]["HOTA"]),
                  "AssA": np.asarray(r["HOTA"]["AssA"]), "DetA": np.asarray(r["HOTA"]["DetA"]),
                  "LocA": np.asarray(r["HOTA"]["LocA"]),
                  "MOTA": float(r["CLEAR"]["MOTA"]), "MOTP": float(r["CLEAR"]["MOTP"]),
                  "IDSW": int(r["CLEAR"]["IDSW"]), "Frag": int(r["CLEAR"]["Frag"]), "MT": int(r["CLEAR"]["MT"]),
                  "PT": int(r["CLEAR"]["PT"]), "ML": int(r["CLEAR"]["ML"]),
                  "CLR_TP": int(r["CLEAR"]["CLR_TP"]), "CLR_FP": int(r["CLEAR"]["CLR_FP"]),
                  "IDF1": float(r["Identity"]["IDF1"]), "IDTP": int(r["Identity"]["IDTP"]),
                  "GT_IDs": int(r["Count"]["GT_IDs"]), "IDs": int(r["Count"]["IDs"])}
    return out
