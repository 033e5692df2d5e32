"""The authors' own tracker (``up-count/uav-dot-track``, ``src/tracking``), run on crowdtrack's detections.

Benchmark only: nothing of it is part of crowdtrack, and nothing of it is copied here. This module
imports the authors' code from a checkout the user points to (``replay.py --authors-code DIR``, the
root of a clone of https://github.com/up-count/uav-dot-track; measured with its HEAD 381f51a) and
drives its ``Tracker`` the way its ``main.py`` does: ``Tracker(dataset, max_age=60, min_hits=30)``
with camera-motion flow, the crop classifier and the correlation filters off (the paper's Baseline
row), one call per frame with the detections as its ``from_numpy_to_detection_results`` makes them
(radius 10 px without altitude), and the tracks its ``CSVWriter`` would write: every track it
returns, at its integer position, with its last detection's confidence.

Its frame argument is used only for its shape when the flow is off, so a read-only broadcast
array of the image's shape stands in for the video. Its ``track.py`` imports the correlation
filters' ``pyeco`` package (a git submodule) at the top even when they are off; when that
submodule is absent, a placeholder module is put in its place (calling it would fail loudly).
Needs ``filterpy`` and OpenCV, as the authors' requirements say.
"""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np

from crowdtrack.types import MotTable


def _import_authors_tracker(code_dir: Path) -> tuple[type, object]:
    """The authors' ``Tracker`` class and ``from_numpy_to_detection_results`` from their checkout."""
    if not (code_dir / "src" / "tracking" / "tracker.py").is_file():
        raise SystemExit(f"{code_dir}: not a checkout of up-count/uav-dot-track (no src/tracking/tracker.py)")
    if str(code_dir) not in sys.path:
        sys.path.insert(0, str(code_dir))
    if not (code_dir / "pyeco" / "eco").exists() and "pyeco.eco" not in sys.modules:
        def _absent(*_args: object, **_kwargs: object) -> None:
            raise RuntimeError("the pyeco submodule is not checked out: correlation filters unavailable")

        package, module = types.ModuleType("pyeco"), types.ModuleType("pyeco.eco")
        module.ECOTracker = _absent  # type: ignore[attr-defined]
        package.eco = module  # type: ignore[attr-defined]
        sys.modules["pyeco"], sys.modules["pyeco.eco"] = package, module
    from src.tracking.detection_result import from_numpy_to_detection_results
    from src.tracking.tracker import Tracker

    return Tracker, from_numpy_to_detection_results


def authors_tracks(det: MotTable, num_frames: int, frame_size: tuple[int, int], code_dir: Path) -> MotTable:
    """The authors' Baseline tracker on one sequence's detections (frames 1..num_frames).

    (Its ``dataset`` argument only picks the crop classifier's weights, which the Baseline does
    not load.)
    """
    tracker_class, to_detections = _import_authors_tracker(code_dir)
    width, height = frame_size
    frame = np.broadcast_to(np.zeros(1, np.uint8), (height, width, 3))  # only its shape is read
    tracker = tracker_class(dataset="dronecrowd", max_age=60, min_hits=30)
    bounds = np.searchsorted(det.frame, np.arange(1, num_frames + 2))
    points = np.column_stack([det.xy, det.conf])
    rows = []
    for f in range(1, num_frames + 1):
        found = tracker(frame, None, f - 1, to_detections(points[bounds[f - 1]:bounds[f]], -1, frame.shape))
        for track in found:
            x, y, _ = track.xyr
            rows.append((f, track.track_id, x, y, track.confidence))
    if not rows:
        return MotTable.empty()
    a = np.array(rows, dtype=float)
    return MotTable.from_points(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:4], a[:, 4])
