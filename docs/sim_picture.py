"""The README's picture of ``crowdtrack sim``: a whole frame (downscaled) beside a crop at 100 %.

Usage::

    crowdtrack sim --preset dronecrowd-like --frames 30 --seed 0 --out /tmp/sim --images
    python docs/sim_picture.py /tmp/sim/dronecrowd-like docs/sim_frame.jpg
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np


def main() -> None:
    folder, out = Path(sys.argv[1]), Path(sys.argv[2])
    frame = cv2.imread(str(folder / "img1" / "000030.jpg"))
    gt = np.loadtxt(folder / "gt" / "gt.txt", delimiter=",")
    rows = gt[(gt[:, 0] == 30) & (gt[:, 6] == 1)]
    xy = rows[:, 2:4] + 10.0
    # the crop: 540 x 540 px around the densest spot of visible people
    counts = [(np.hypot(*(xy - p).T) < 150).sum() for p in xy]
    cx, cy = xy[int(np.argmax(counts))]
    h, w = frame.shape[:2]
    x0, y0 = int(np.clip(cx - 270, 0, w - 540)), int(np.clip(cy - 270, 0, h - 540))
    crop = frame[y0:y0 + 540, x0:x0 + 540].copy()
    small = cv2.resize(frame, (960, 540), interpolation=cv2.INTER_AREA)
    cv2.rectangle(small, (x0 // 2, y0 // 2), ((x0 + 540) // 2, (y0 + 540) // 2), (255, 255, 255), 2)
    cv2.imwrite(str(out), np.concatenate([small, np.full((540, 8, 3), 255, np.uint8), crop], axis=1),
                [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {out}: frame 30 at half size, and the 540 x 540 px crop at ({x0}, {y0}) at 100 %")


if __name__ == "__main__":
    main()
