"""What surrounds the network: training heatmaps from points, and points from predicted heatmaps.

Both follow the authors' DOT code (its target drawing and its peak finding):

* a person's target is a CenterNet Gaussian of radius 1 on the mask grid: a 3 x 3 stamp of
  ``exp(-(dx^2 + dy^2) / (2 sigma^2))`` with sigma = 0.5 (1 at the centre, e^-2 at the
  4-neighbours, e^-4 at the diagonals), stamps merged by per-pixel maximum, at mask pixel
  ``(int(x * mask_w / frame_w), int(y * mask_h / frame_h))``;
* inference keeps the pixels whose sigmoid equals its 3 x 3 max-pool (plateaus keep every tied
  pixel) and exceeds 0.2, at frame point ``(col * frame_w / mask_w, row * frame_h / mask_h)`` with no
  half-pixel shift, confidence the sigmoid at the peak.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

#: Peaks below this probability are not people (the paper's threshold).
PEAK_THRESHOLD = 0.2

_STAMP = np.exp(-np.array([[2.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 2.0]]) / (2 * 0.5**2))


def heatmap_target(points: np.ndarray, frame_size: tuple[int, int], mask_size: tuple[int, int]) -> np.ndarray:
    """(H_mask, W_mask) float32 target for points (N, 2) in frame pixels; sizes are (width, height).

    >>> t = heatmap_target(np.array([[4.0, 4.0]]), (8, 8), (4, 4))
    >>> t[2, 2], round(float(t[2, 1]), 3), round(float(t[1, 1]), 3)
    (np.float32(1.0), 0.135, 0.018)
    """
    (fw, fh), (mw, mh) = frame_size, mask_size
    target = np.zeros((mh, mw), np.float32)
    if len(points) == 0:
        return target
    col = (points[:, 0] * (mw / fw)).astype(np.int64)
    row = (points[:, 1] * (mh / fh)).astype(np.int64)
    inside = (col >= 0) & (col < mw) & (row >= 0) & (row < mh)
    col, row = col[inside], row[inside]
    for dy in (-1, 0, 1):  # nine shifted stamps for all points at once, merged by maximum
        for dx in (-1, 0, 1):
            r, c = row + dy, col + dx
            ok = (r >= 0) & (r < mh) & (c >= 0) & (c < mw)
            np.maximum.at(target, (r[ok], c[ok]), np.float32(_STAMP[dy + 1, dx + 1]))
    return target


def peak_mask(prob: torch.Tensor, threshold: float) -> torch.Tensor:
    """(B, 1, H, W) bool: pixels equal to their 3 x 3 max-pool (ties all kept) with probability above ``threshold``.

    On probabilities, as the authors' code does it: where float32's sigmoid saturates at 1, neighbouring
    pixels tie and are all kept, which a mask on logits would not reproduce. This is the definition;
    inference and the detection loss find the same pixels sparsely with ``peak_pixels`` (tested equal).
    """
    return (prob == F.max_pool2d(prob, 3, stride=1, padding=1)) & (prob > threshold)


def peak_pixels(prob: torch.Tensor, threshold: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The pixels of ``peak_mask`` as (batch, row, col) index tensors in row-major order, found sparsely.

    Only pixels above the threshold (a few per person) are compared with their eight neighbours,
    so a frame costs a pass for the threshold instead of a dense max-pool (7 ms of a 960 x 544
    frame on this CPU, against well under 1 ms). The same pixels as ``peak_mask``: a pixel equals
    its 3 x 3 max-pool exactly when no neighbour is larger, and outside the map nothing is.
    """
    b, _, r, c = torch.nonzero(prob > threshold, as_tuple=True)
    if len(b) == 0:
        return b, r, c
    padded = F.pad(prob[:, 0], (1, 1, 1, 1), value=-1.0)  # probabilities are >= 0: the border never wins
    centre = prob[b, 0, r, c]
    is_peak = torch.ones_like(centre, dtype=torch.bool)
    for dy in (0, 1, 2):  # eight vectorised comparisons over all candidates
        for dx in (0, 1, 2):
            if (dy, dx) != (1, 1):
                is_peak &= centre >= padded[b, r + dy, c + dx]
    return b[is_peak], r[is_peak], c[is_peak]


def peaks(logits: torch.Tensor, frame_size: tuple[int, int], threshold: float = PEAK_THRESHOLD
          ) -> list[np.ndarray]:
    """Points of every image of a batch of head-0 logits (B, 1, H, W): a list of (N, 3) x, y, conf.

    >>> z = torch.full((1, 1, 4, 4), -9.0); z[0, 0, 1, 2] = 2.0
    >>> peaks(z, (8, 8))[0].round(3).tolist()
    [[4.0, 2.0, 0.881]]
    """
    prob = torch.sigmoid(logits.float())
    batch, rows, cols = peak_pixels(prob, threshold)
    conf = prob[batch, 0, rows, cols]
    fw, fh = frame_size
    h, w = logits.shape[-2:]
    points = torch.stack([cols.double() * (fw / w), rows.double() * (fh / h), conf.double()], dim=1).numpy() \
        if len(rows) else np.zeros((0, 3))
    return np.split(points, np.searchsorted(batch.numpy(), np.arange(1, logits.shape[0])))
