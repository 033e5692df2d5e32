"""Running a trained localiser: frames in, people (points with confidences) and feature maps out.

``crowdtrack.io.weights.load_localiser(path)`` builds one from our DOT-lite checkpoints (``crowdtrack
train localiser``) or the authors' DOT Lightning checkpoints (``checkpoint.py``). A call takes one BGR
uint8 frame (OpenCV's order, as videos decode) and returns ``(points (N, 3) x, y, confidence in
frame pixels, features (16, H/2, W/2) float32)``. Frames are padded to the network's multiple of
32 and the outputs cropped back; frames of more pixels than a ``tile`` square (4K) are run in overlapping tiles
whose centres are stitched, so memory stays bounded (a 3840 x 2160 frame is two 2304 x 2176
tiles) and the detections are the whole frame's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from crowdtrack.errors import ConfigError, InputError, check_range
from crowdtrack.localise.dot_lite import (
    DotLite,
    dot_lite_config,
    fold_input_normalisation,
    fuse_for_inference,
)
from crowdtrack.localise.postprocess import PEAK_THRESHOLD, peaks
from crowdtrack.localise.train import RGB_MEAN, RGB_STD, normalise

#: Overlap of neighbouring tiles, frame px (a multiple of 32): each tile keeps its part more than
#: this far from its borders. At 192 px the detections of tiled and whole 1080p frames were the
#: same (at 64 px 3 of 1,268 differed, at 128 px 1; 512 px tiles, dronecrowd-like and
#: upcount-like frames); the test suite checks it.
TILE_OVERLAP = 192


class Localiser:
    """A DOT-lite (or DOT) network with its pre- and post-processing."""

    def __init__(self, model: nn.Module, threshold: float = PEAK_THRESHOLD, tile: int = 2304,
                 takes_raw_bgr: bool = False, tile_overlap: int = TILE_OVERLAP) -> None:
        if tile % 32 or tile_overlap % 32 or tile < 2 * tile_overlap + 64:
            raise ConfigError("tile", f"tiles of {tile} px with {tile_overlap} px overlap: both must be multiples "
                                      "of 32 and a tile at least twice the overlap + 64")
        check_range(threshold, "threshold", 0.0, 1.0, high_open=True)
        self.model = model.eval()
        self.threshold = threshold
        self.tile, self.tile_overlap = tile, tile_overlap
        self.takes_raw_bgr = takes_raw_bgr  # the normalisation is folded into the model (DOT-lite)

    @classmethod
    def from_state(cls, state: Mapping[str, Any], source: str, **kwargs: Any) -> Localiser:
        """A DOT-lite from what one of our checkpoints holds (``crowdtrack train localiser``'s
        ``best.pt``: ``architecture``, ``model_config`` and ``model``), made fast for inference.

        Reading the file is :func:`crowdtrack.io.weights.load_localiser`'s job.

        Raises:
            InputError: naming ``source`` for weights of another layout.
        """
        config = dot_lite_config(state, source)
        model = DotLite(config)
        result = model.load_state_dict(state["model"], strict=False)
        if result.missing_keys or result.unexpected_keys:
            raise InputError(source, f"not a DOT-lite of this layout: missing {result.missing_keys[:10]}, "
                                     f"unexpected {result.unexpected_keys[:10]}")
        fast = fold_input_normalisation(fuse_for_inference(model), RGB_MEAN, RGB_STD)
        return cls(fast, takes_raw_bgr=True, **kwargs)

    def __call__(self, frame_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) people (x, y, confidence) in frame pixels, and the (16, H/2, W/2) feature map."""
        _check_frame(frame_bgr)
        h, w = frame_bgr.shape[:2]
        if self.tiled(h, w):
            logit, feats = self._tiled(frame_bgr)
            return self._finish(logit[None], feats[None], h, w)[0]
        return self.batch([frame_bgr])[0]

    def batch(self, frames: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
        """``self(frame)`` for several frames of one size in one pass of the network (what a GPU
        wants; on a CPU it saves little). Frames larger than ``tile`` go one by one, tiled.

        Raises:
            InputError: for a frame that is not an (H, W, 3) uint8 image, or frames of different sizes.
        """
        if not len(frames):
            return []
        for frame in frames:
            _check_frame(frame)
        h, w = frames[0].shape[:2]
        if any(f.shape != frames[0].shape for f in frames):
            raise InputError("frames", f"a batch holds frames of one size; got {sorted({f.shape for f in frames})}")
        if self.tiled(h, w):
            return [self(f) for f in frames]
        ph, pw = -h % self.multiple, -w % self.multiple
        stack = np.stack(frames)
        if ph or pw:
            stack = np.pad(stack, ((0, 0), (0, ph), (0, pw), (0, 0)), mode="reflect")
        logit, feats = self._run(stack)
        return self._finish(logit, feats, h, w)

    def _finish(self, logit: np.ndarray, feats: np.ndarray, h: int, w: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Peaks and cropped feature maps of (B, h', w') logits and (B, 16, h', w') features of frames h x w."""
        down = self.down_scale
        found = peaks(torch.from_numpy(logit)[:, None], (down * logit.shape[2], down * logit.shape[1]),
                      self.threshold)
        crop = (slice(None), slice(None, -(-h // down)), slice(None, -(-w // down)))
        return [(p[(p[:, 0] < w) & (p[:, 1] < h)], f[crop]) for p, f in zip(found, feats, strict=True)]

    def tiled(self, h: int, w: int) -> bool:
        """Whether an h x w frame is run in tiles: when it holds more pixels than one tile (memory goes
        with the area; a 2400 x 1350 frame, a 4K frame shrunk for the localiser, runs whole)."""
        return h * w > self.tile * self.tile or max(h, w) > 2 * self.tile

    @property
    def down_scale(self) -> int:
        """Frame pixels per output pixel: 2 for DOT-lite and the DroneCrowd DOT, 4 for the UP-COUNT DOT."""
        return int(getattr(self.model, "down_scale", 2))

    @property
    def multiple(self) -> int:
        """Frame sides must be multiples of this (the encoder's 32 at output resolution)."""
        return 32 * self.down_scale // 2 if isinstance(self.model, DotLite) else 32 * self.down_scale

    def _run(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Logits (B, H/2, W/2) and features (B, 16, H/2, W/2) of (B, H, W, 3) BGR images whose sides
        are multiples of 32."""
        with torch.inference_mode():
            if self.takes_raw_bgr:  # the uint8 (B, H, W, 3) array seen as NCHW; the stem converts it as it pads
                x = torch.from_numpy(np.ascontiguousarray(bgr)).permute(0, 3, 1, 2)
            else:
                x = torch.stack([normalise(np.ascontiguousarray(b[..., ::-1])) for b in bgr]) \
                    .contiguous(memory_format=torch.channels_last)
                x = x.to(next(self.model.parameters()).dtype)  # a bf16 model (crowdtrack.localise.precision)
            logits, feats = self.model(x)
        # the features stay in the network's channels-last memory: a strided (16, h, w) view, no copy
        return logits[0][:, 0].float().numpy(), feats.float().numpy()

    def _tiled(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Overlapping tiles of ``self.tile`` px; each contributes its part away from its borders."""
        if self.down_scale != 2:
            raise InputError("frame", "tiling is for DOT-lite and the DroneCrowd DOT (2 frame px per output px)")
        h, w = bgr.shape[:2]
        size, overlap = self.tile, self.tile_overlap
        step = size - 2 * overlap
        H, W = h + (-h % 32), w + (-w % 32)  # noqa: N806 (padded sizes)
        padded = np.pad(bgr, ((0, H - h), (0, W - w), (0, 0)), mode="reflect")
        logit = np.zeros((H // 2, W // 2), np.float32)
        feats = np.zeros((16, H // 2, W // 2), np.float32)
        corners = [(y0, x0, min(y0, max(H - size, 0)), min(x0, max(W - size, 0)))
                   for y0 in range(0, max(H - 2 * overlap, 1), step) for x0 in range(0, max(W - 2 * overlap, 1), step)]
        # the tiles, all of one size, go through the network as one batch
        tile_logits, tile_feats = self._run(np.stack([padded[ty:ty + size, tx:tx + size] for _, _, ty, tx in corners]))
        for k, (y0, x0, ty, tx) in enumerate(corners):  # a loop over a few tiles
            keep_y0 = 0 if y0 == 0 else overlap
            keep_x0 = 0 if x0 == 0 else overlap
            ys, xs = slice((ty + keep_y0) // 2, (ty + size) // 2), slice((tx + keep_x0) // 2, (tx + size) // 2)
            logit[ys, xs] = tile_logits[k, keep_y0 // 2:, keep_x0 // 2:]
            feats[:, ys, xs] = tile_feats[k, :, keep_y0 // 2:, keep_x0 // 2:]
        return logit, feats


def _check_frame(frame: object) -> None:
    if not (isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3):
        got = f"{frame.dtype} {frame.shape}" if isinstance(frame, np.ndarray) else type(frame)
        raise InputError("frame", f"expected an (H, W, 3) uint8 BGR image, got {got}")

