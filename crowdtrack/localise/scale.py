"""Running the localiser on a smaller frame where people are larger than it needs.

The localiser's cost grows with the frame's area, while what it must resolve is a person: where the
flight's altitude and the camera say that the smallest person in view is many pixels across (a
low flight, a 4K camera), the frame can be shrunk before the network sees it, and the points
scaled back, without losing people. How far is measured, not assumed: on the localiser's held-out
clips, shrinking cost at most about one point of L-AP@10 (in the frame's own pixels) as long as
people stayed at least :data:`MIN_PERSON_PX` across, and several points below that (the table and
its command are in the benchmarks page of the docs). A frame is never enlarged, and a flight that
climbs is judged at its highest point.

The feature map keeps the shrunk frame's resolution; the correlation filters read its scale from
the frame and feature sizes, and the crop classifier crops the full frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.localise.infer import Localiser

#: A person's width seen from above, m (shoulders: the renderer's 0.46 m).
PERSON_WIDTH_M = 0.46
#: The narrowest a person may become in the shrunk frame, px.
MIN_PERSON_PX = 12.0
#: Scales are multiples of this (a handful of frame sizes, each a stable choice).
SCALE_STEP = 1.0 / 16.0
#: A camera looking this close to the horizon (degrees below it, at the top of the frame) sees people
#: far away, too small to say: the frame is not shrunk.
MIN_DEPRESSION_DEG = 10.0


def smallest_person_px(focal_px: float, altitude_m: float, pitch_deg: float = -90.0, vfov_deg: float = 0.0,
                       head_height_m: float = 1.7) -> float:
    """Width in pixels of the smallest (farthest) person in view: at the top edge of a camera pitched
    ``pitch_deg`` (-90 looking straight down) with a vertical field of view ``vfov_deg``, flying
    ``altitude_m`` above the ground; 0 when the top edge is near the horizon.

    >>> round(smallest_person_px(1396.8, 100.0), 2)  # dronecrowd-like: 1080p, 69 degrees, 100 m
    6.54
    """
    depression = -pitch_deg - vfov_deg / 2.0  # of the top edge's ray below the horizon
    if depression < MIN_DEPRESSION_DEG:
        return 0.0
    height = max(altitude_m - head_height_m, 1e-3)
    distance = height / math.sin(math.radians(min(depression, 90.0)))
    return focal_px * PERSON_WIDTH_M / distance


def input_scale(person_px: float, min_person_px: float = MIN_PERSON_PX) -> float:
    """The frame's scale for the localiser: the smallest multiple of :data:`SCALE_STEP` that keeps a
    person of ``person_px`` at least ``min_person_px`` wide, and never above 1.

    >>> input_scale(6.5), input_scale(19.9), input_scale(40.0)
    (1.0, 0.625, 0.3125)
    """
    if not math.isfinite(person_px) or person_px <= min_person_px:
        return 1.0
    return min(1.0, math.ceil(min_person_px / person_px / SCALE_STEP) * SCALE_STEP)


class ScaledLocaliser:
    """A localiser that sees each frame shrunk by ``scale`` and gives points in the frame's pixels.

    Attributes:
        localiser: the network and its pre- and post-processing.
        scale: frame scale for the network, in (0, 1].
    """

    def __init__(self, localiser: Localiser, scale: float) -> None:
        if not 0.0 < scale <= 1.0:
            raise ConfigError("scale", f"the localiser's input scale must be in (0, 1], got {scale}")
        self.localiser, self.scale = localiser, float(scale)

    def __call__(self, frame_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) people (x, y, confidence) in the frame's pixels, and the shrunk frame's feature map."""
        if self.scale == 1.0:
            return self.localiser(frame_bgr)
        h, w = frame_bgr.shape[:2]
        size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        found, features = self.localiser(cv2.resize(frame_bgr, size, interpolation=cv2.INTER_AREA))
        found = found.copy()  # pixel centres map to pixel centres, as the resize maps them
        found[:, 0] = (found[:, 0] + 0.5) * (w / size[0]) - 0.5
        found[:, 1] = (found[:, 1] + 0.5) * (h / size[1]) - 0.5
        return found, features
