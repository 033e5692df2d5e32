"""Frames with the tracks drawn on them: each confirmed person's point and recent trail."""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

from crowdtrack.types import TrackedPoints

#: Frames of trail drawn behind each person in the annotated video.
TRAIL_FRAMES = 30


def annotate(rgb: np.ndarray, trails: deque[TrackedPoints]) -> np.ndarray:
    """The frame with each confirmed person's trail (older frames in ``trails``) and current point.

    Colours come from the ids (a fixed hash), so a person keeps their colour; every point of every
    trail is stamped at once, no loop over people.
    """
    out = rgb.copy()
    h, w = out.shape[:2]
    for age, points in enumerate(reversed(trails)):
        if len(points) == 0:
            continue
        size = 3 if age == 0 else 1
        xy = np.floor(points.xy).astype(np.int64)
        colour = _colours(points.id)
        dy, dx = np.mgrid[-size:size + 1, -size:size + 1]
        ys, xs = (xy[:, 1, None] + dy.ravel()).ravel(), (xy[:, 0, None] + dx.ravel()).ravel()
        keep = (ys >= 0) & (ys < h) & (xs >= 0) & (xs < w)
        out[ys[keep], xs[keep]] = np.repeat(colour, dy.size, axis=0)[keep]
    return out


def _colours(ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 bright colours from ids (golden-ratio hues)."""
    hue = ((ids.astype(np.float64) * 0.618033988749895) % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hue, np.full_like(hue, 230), np.full_like(hue, 255)], axis=1)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]
