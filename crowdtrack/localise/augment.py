"""Training crops that look like footage the simulator does not render: the localiser's augmentation.

The shipped weights must hold on drone footage unlike their training clips, so each training crop
is taken at a random scale (0.5-1.8: a person's size in pixels varies with altitude, focal length
and tilt), any rotation (drones face every way) and a mirror image, then given what cameras and
codecs do to a picture and the renderer does not: gamma and contrast, colour casts and
saturation, haze, blur (defocus or motion), sensor noise (correlated over a pixel or two, as
demosaiced noise is) and JPEG compression. Each effect is drawn with its own probability, so some
crops stay clean. The geometric part is one affine warp of the whole frame into the crop, so a crop
costs about as much as the old crop-and-flip.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

#: The range of scale factors (log-uniform) and how often a crop is rotated by any angle (the others
#: by a multiple of 90 degrees).
SCALE_RANGE = (0.5, 1.8)
ANY_ANGLE_P = 0.5


def wide_crop(image: np.ndarray, points: np.ndarray, crop: int, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
    """A ``crop`` x ``crop`` augmented RGB uint8 crop of ``image`` and the points (N, 2) inside it.

    >>> img = np.full((300, 400, 3), 128, np.uint8)
    >>> out, pts = wide_crop(img, np.array([[200.0, 150.0]]), 64, np.random.default_rng(0))
    >>> out.shape, out.dtype, pts.shape[1]
    ((64, 64, 3), dtype('uint8'), 2)
    """
    out, pts = _geometry(image, points, crop, rng)
    return _photometry(out, rng), pts


def _geometry(image: np.ndarray, points: np.ndarray, crop: int, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
    h, w = image.shape[:2]
    scale = math.exp(rng.uniform(math.log(SCALE_RANGE[0]), math.log(SCALE_RANGE[1])))
    angle = rng.uniform(0.0, 2 * math.pi) if rng.random() < ANY_ANGLE_P else rng.integers(4) * math.pi / 2
    mirror = -1.0 if rng.random() < 0.5 else 1.0
    # where in the frame the crop's centre falls (the frame's part the crop can see at this scale)
    half = crop / (2 * scale)
    cx = rng.uniform(min(half, w / 2), max(w - half, w / 2))
    cy = rng.uniform(min(half, h / 2), max(h - half, h / 2))
    cos, sin = math.cos(angle) * scale, math.sin(angle) * scale
    # frame -> crop: translate the centre to the origin, rotate and scale (and mirror x), centre in the crop
    m = np.array([[mirror * cos, -mirror * sin, 0.0], [sin, cos, 0.0]])
    m[:, 2] = np.array([crop / 2, crop / 2]) - m[:, :2] @ np.array([cx, cy])
    out = cv2.warpAffine(image, m, (crop, crop), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    pts = points @ m[:, :2].T + m[:, 2] if len(points) else np.zeros((0, 2))
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < crop) & (pts[:, 1] >= 0) & (pts[:, 1] < crop)
    return out, pts[inside]


def _photometry(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    x = img.astype(np.float32)
    if rng.random() < 0.5:  # gamma: dark or washed-out exposures
        x = 255.0 * (x / 255.0) ** math.exp(rng.uniform(math.log(0.5), math.log(2.0)))
    x = x * rng.uniform(0.6, 1.4) + rng.uniform(-30, 30)  # contrast, brightness
    if rng.random() < 0.5:  # colour cast (white balance)
        x = x * rng.uniform(0.85, 1.15, 3).astype(np.float32)
    if rng.random() < 0.3:  # saturation
        grey = x.mean(axis=2, keepdims=True)
        x = grey + (x - grey) * rng.uniform(0.3, 1.4)
    if rng.random() < 0.25:  # haze: the picture veiled towards a light, slightly blue grey
        veil = np.array([rng.uniform(150, 220)] * 2 + [rng.uniform(170, 240)], np.float32)
        alpha = rng.uniform(0.1, 0.5)
        x = x * (1 - alpha) + veil * alpha
    x = np.clip(x, 0, 255)
    if rng.random() < 0.35:
        x = _blur(x, rng)
    if rng.random() < 0.5:  # sensor noise, correlated over about a pixel, mostly shared by the channels
        sigma = rng.uniform(1.0, 12.0)
        noise = rng.normal(0.0, 1.0, x.shape[:2] + (1,)).astype(np.float32) * 0.8
        noise = noise + rng.normal(0.0, 0.6, x.shape).astype(np.float32)
        noise = cv2.GaussianBlur(noise, (0, 0), 0.7).reshape(x.shape)
        x = x + noise * (sigma / max(float(noise.std()), 1e-6))
    out = np.clip(x, 0, 255).astype(np.uint8)
    if rng.random() < 0.4:  # compression
        ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(20, 91))])
        if ok:
            out = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return out


def _blur(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if rng.random() < 0.5:  # defocus
        return cv2.GaussianBlur(x, (0, 0), rng.uniform(0.4, 1.8))
    length = int(rng.integers(3, 12))  # motion along a random direction
    kernel = np.zeros((length, length), np.float32)
    kernel[length // 2, :] = 1.0 / length
    rot = cv2.getRotationMatrix2D(((length - 1) / 2, (length - 1) / 2), rng.uniform(0, 180), 1.0)
    kernel = cv2.warpAffine(kernel, rot, (length, length))
    return cv2.filter2D(x, -1, kernel / max(float(kernel.sum()), 1e-6))
