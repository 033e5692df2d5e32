"""Feed a detector of your own to crowdtrack's tracker, frame by frame.

Usage: python examples/custom_detector.py

Any detector that gives points (x, y in pixels) and confidences per frame can drive the tracker.
Here a simple one stands in for yours: OpenCV's blob detector on a simulated clip's frames (dark
heads on lighter ground). The camera's motion is estimated from the image and handed to the tracker
with the frame, as crowdtrack's own pipeline does.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

import crowdtrack as ct


def blob_detector() -> cv2.SimpleBlobDetector:
    params = cv2.SimpleBlobDetector_Params()
    params.filterByColor, params.blobColor = True, 0  # dark blobs
    params.filterByArea, params.minArea, params.maxArea = True, 4, 200
    params.filterByCircularity = params.filterByConvexity = params.filterByInertia = False
    return cv2.SimpleBlobDetector_create(params)


def detect(detector: cv2.SimpleBlobDetector, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) points and (N,) confidences of one frame."""
    found = detector.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    points = np.array([k.pt for k in found], dtype=np.float64).reshape(-1, 2)
    return points, np.full(len(points), 0.9)


def main() -> None:
    clip = ct.simulate("tiny", Path(tempfile.mkdtemp(prefix="crowdtrack-example-")), seed=3, frames=60)
    tracker = ct.Tracker(ct.preset("crowdtrack"))
    motion = ct.CameraMotionEstimator()
    detector = blob_detector()
    seen: set[int] = set()
    for index, rgb in ct.open_source(clip / "tiny.mp4"):
        points, scores = detect(detector, rgb)
        camera = motion.update(rgb, exclude=points)
        shown = tracker.step(ct.FrameContext(index, points, scores, warp=camera.warp if camera.ok else None,
                                             frame_size=(rgb.shape[1], rgb.shape[0])))
        seen.update(shown.id.tolist())
        if index % 20 == 0:
            print(f"frame {index}: {len(points)} detections, {len(shown)} people shown")
    print(f"{len(seen)} people tracked")


if __name__ == "__main__":
    main()
