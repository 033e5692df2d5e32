"""Trajectory validation by a crop classifier (the paper's CLS): is there a person at this point?

The paper's small CNN: two blocks of 3 x 3 convolution (3 -> 8, 8 -> 16, padding 1), ReLU and
2 x 2 max-pooling, a linear layer 16 * 12 * 12 -> 1 and a sigmoid, on a 48 x 48 crop around the
point scaled to [0, 1]. The crop is a square of half-side ``int(1.5 r)`` around the point, with
``r`` the altitude-aware object radius (10 px at 100 m and above, ``10 * 100 / altitude`` below:
the ALT formula), clipped to the frame and resized to 48 x 48 with bilinear interpolation, as
the authors' ``Classificator.predict`` does.

What the tracker does with it (``TrackerConfig.classify_*``): while a new track has been matched
for at least ``min_hits - 3`` frames, the crop at its detection is classified every frame; when it
reaches ``min_hits`` it is confirmed only if the mean probability is above 0.8, and dropped
otherwise.

Batched: all crops of a frame are cut and resized by one ``grid_sample`` call on the whole image
(their sampling grids side by side) and classified in one forward pass; no loop over people.
The sampling positions are OpenCV's (``cv2.resize``, ``INTER_LINEAR``, inside the clipped ROI), so
the batch equals the authors' per-crop ``crop -> cv2.resize -> / 255`` up to OpenCV's 8-bit
fixed-point rounding: within one grey level, and the probabilities within 0.015 (tested).

Weights: the authors' (their released ``cls_*.pth`` files, a bare state dict with keys
``conv1.* conv2.* fc.*``; trained on OpenCV's BGR frames, so their crops are fed in BGR), or our
own (``crowdtrack train classifier``: a dict with ``state_dict`` and ``channels``, RGB). The
shipped weights (``crowdtrack/track/weights/cls-sim.pt``, read by
:func:`crowdtrack.io.weights.load_classifier`) were trained on simulated clips with the simulator's clutter
as hard negatives: validation accuracy 0.965 on background, 0.945 on people (0.955 overall; the
paper's weights reach 0.939 on DroneCrowd and 0.987 on UP-COUNT-TRACK, on real video).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from crowdtrack.errors import InputError

#: Side of the classifier's input, px.
CROP_PX = 48
#: The crop's half-side as a multiple of the object radius.
CROP_RADII = 1.5
#: Object radius at 100 m and above, px (half the 20 px object size; the ALT formula below).
OBJECT_RADIUS_PX = 10.0
_KEYS = {"conv1.weight": (8, 3, 3, 3), "conv1.bias": (8,), "conv2.weight": (16, 8, 3, 3), "conv2.bias": (16,),
         "fc.weight": (1, 16 * 12 * 12), "fc.bias": (1,)}


def object_radius(altitude_m: float | None) -> float:
    """The altitude-aware object radius ``max(10, 100 / altitude * 10)`` px (10 without an altitude).

    >>> object_radius(None), object_radius(100.0), object_radius(50.0)
    (10.0, 10.0, 20.0)
    """
    if altitude_m is None:
        return OBJECT_RADIUS_PX
    return max(OBJECT_RADIUS_PX, 100.0 / altitude_m * OBJECT_RADIUS_PX)


class CropNet(nn.Module):
    """The paper's classifier network; ``forward`` gives logits (N,), ``probability`` the sigmoid."""

    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 8, kernel_size=3, padding=1)
        self.conv2 = nn.Conv2d(8, 16, kernel_size=3, padding=1)
        self.fc = nn.Linear(16 * 12 * 12, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.max_pool2d(F.relu(self.conv1(x)), 2)
        x = F.max_pool2d(F.relu(self.conv2(x)), 2)
        return self.fc(x.flatten(1))[:, 0]


@dataclass(frozen=True, slots=True, eq=False)
class CropClassifier:
    """A trained network and the channel order of the crops it was trained on.

    Attributes:
        net: the network (in eval mode).
        channels: ``"rgb"`` or ``"bgr"`` (the authors' weights: trained on OpenCV's frames).
        source: where the weights came from, for messages and summaries.
    """

    net: CropNet
    channels: str = "rgb"
    source: str = ""

    def probabilities(self, image: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
        """(N,) probability that a person stands at each point of ``xy`` (N, 2) in the RGB ``image``."""
        if len(xy) == 0:
            return np.zeros(0)
        batch = crops(image, xy, radius, bgr=self.channels == "bgr").contiguous(memory_format=torch.channels_last)
        with torch.inference_mode():
            return torch.sigmoid(self.net(batch)).double().numpy()


def crops(image: np.ndarray, xy: np.ndarray, radius: float, bgr: bool = False) -> torch.Tensor:
    """(N, 3, 48, 48) float crops in [0, 1] around ``xy`` (crowdtrack px), as the authors cut them.

    The authors' crop of a point at integer (x, y) is ``frame[y - h: y + h, x - h: x + h]`` with
    ``h = int(1.5 r)``, clipped to the frame, then ``cv2.resize(roi, (48, 48))``; their points are
    the tracker's integer positions, here ``floor`` of crowdtrack's continuous ones. Output pixel
    ``j`` of a ROI of width ``w`` starting at ``x1`` samples ``x1 + (j + 0.5) w / 48 - 0.5``, clamped
    to the ROI (OpenCV's replicated border), bilinearly. All windows are gathered from the uint8
    image at once (a ``2h + 1`` square each, the border replicated, which the clamped samples
    never weigh) and resampled by one ``grid_sample``: the whole image is never converted.
    """
    height, width = image.shape[:2]
    half = int(CROP_RADII * radius)
    centre = np.floor(np.asarray(xy, dtype=np.float64)).astype(np.int64)
    lo = np.clip(centre - half, 0, [width, height])
    hi = np.clip(centre + half, 0, [width, height])
    hi = np.maximum(hi, lo + 1)  # a point beyond the border still gets its nearest pixel
    lo = np.minimum(lo, [width - 1, height - 1])
    size = hi - lo
    j = np.arange(CROP_PX) + 0.5
    # source pixel coordinates (OpenCV's integer-centred), per crop and output pixel
    sx = np.clip(lo[:, :1] + j * size[:, :1] / CROP_PX - 0.5, lo[:, :1], hi[:, :1] - 1)
    sy = np.clip(lo[:, 1:] + j * size[:, 1:] / CROP_PX - 0.5, lo[:, 1:], hi[:, 1:] - 1)
    side = 2 * half + 1
    start = lo  # each window starts at its ROI, so every sample (and its right/lower neighbour) is inside
    rows = np.clip(start[:, 1:] + np.arange(side), 0, height - 1)
    cols = np.clip(start[:, :1] + np.arange(side), 0, width - 1)
    windows = image[rows[:, :, None], cols[:, None, :]]  # (N, S, S, 3) uint8
    n = len(centre)
    grid = np.empty((n, CROP_PX, CROP_PX, 2))
    grid[..., 0] = ((2 * (sx - start[:, :1]) + 1) / side - 1)[:, None, :]  # align_corners=False
    grid[..., 1] = ((2 * (sy - start[:, 1:]) + 1) / side - 1)[:, :, None]
    picture = torch.from_numpy(windows).permute(0, 3, 1, 2).float()
    if bgr:
        picture = picture.flip(1)
    out = F.grid_sample(picture, torch.from_numpy(grid).float(), mode="bilinear", padding_mode="border",
                        align_corners=False)
    return out / 255.0


def classifier_from_state(blob: object, source: str) -> CropClassifier:
    """The classifier of a loaded weights object: the authors' bare state dict (BGR) or a crowdtrack
    checkpoint (a dict with ``state_dict`` and ``channels``).

    Raises:
        InputError: naming ``source`` when the object holds other weights.
    """
    channels = "bgr"
    if isinstance(blob, dict) and "state_dict" in blob:
        channels = str(blob.get("channels", "rgb"))
        blob = blob["state_dict"]
    if not isinstance(blob, dict):
        raise InputError(source, "expected a state dict of the crop classifier")
    shapes = {k: tuple(v.shape) for k, v in blob.items() if isinstance(v, torch.Tensor)}
    if shapes != _KEYS:
        missing = sorted(set(_KEYS) - set(shapes))
        wrong = sorted(k for k in set(_KEYS) & set(shapes) if shapes[k] != _KEYS[k])
        extra = sorted(set(shapes) - set(_KEYS))
        raise InputError(source, f"not the crop classifier's weights (missing {missing}, wrong shape {wrong}, "
                                 f"unexpected {extra[:5]})")
    if channels not in ("rgb", "bgr"):
        raise InputError(source, f"channels must be rgb or bgr, got {channels!r}")
    net = CropNet()
    net.load_state_dict(blob)
    net.eval().to(memory_format=torch.channels_last)  # the same numbers, several times faster on the CPU
    return CropClassifier(net, channels, source)


def classifier_state(classifier: CropClassifier) -> dict[str, object]:
    """What a crowdtrack classifier checkpoint holds (``classifier_from_state`` reads it back)."""
    return {"state_dict": classifier.net.state_dict(), "channels": classifier.channels}
