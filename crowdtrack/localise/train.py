"""Training the localiser on frames with point labels, on a CPU (or CUDA when present).

Data: frames with their people's points (:class:`LabelledFrames`; ``crowdtrack.io.training_data``
reads them from the MOT layout that ``crowdtrack sim --images`` writes and that DroneCrowd and
UP-COUNT-TRACK use once their frames are extracted). Each step draws random crops (side a
multiple of 32) of random frames with flips, a random scale (0.8 - 1.25) and colour jitter, and
trains with the DOT loss (``losses.py``) by AdamW and a cosine schedule. Every epoch ends with
L-mAP and L-AP@10 on the validation sequences (whole frames) and a checkpoint (model, optimiser,
schedule, epoch), from which ``resume`` continues exactly. Deterministic for a seed on the CPU.

The paper trains with lr 3e-4, batch 8 of whole frames, for up to 100 epochs on a GPU; on two CPU
cores crops and a higher learning rate (2e-3 by default) are what fits in an hour.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import cv2
import numpy as np
import torch

from crowdtrack.errors import ConfigError, require
from crowdtrack.localise.augment import wide_crop
from crowdtrack.localise.dot_lite import DotLite, DotLiteConfig, dot_lite_config
from crowdtrack.localise.losses import dot_loss
from crowdtrack.localise.postprocess import heatmap_target, peaks
from crowdtrack.metrics.localisation import localisation_ap

#: Per-channel RGB mean and std the frames are normalised with (DroneCrowd's, as in the authors' code).
RGB_MEAN = np.array([0.38051389, 0.38728308, 0.37517634], np.float32)
RGB_STD = np.array([0.23425215, 0.2339074, 0.24194536], np.float32)


#: Pixels of one step's crops (batch x crop x crop) at most: 64 crops of 2048 px, some 20 GB of activations.
MAX_BATCH_PIXELS = 64 * 2048**2


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """How to train.

    Attributes:
        epochs: passes of ``steps_per_epoch`` steps.
        steps_per_epoch: optimiser steps per epoch.
        batch: crops per step.
        crop: crop side, px (a multiple of 32).
        lr: peak learning rate of AdamW (cosine decay to 0 over the run).
        weight_decay: AdamW's.
        seed: everything random (crops, augmentation, initial weights).
        augment: ``wide`` (:mod:`crowdtrack.localise.augment`: any scale from 0.5 to 1.8, any
            rotation, gamma, colour casts, haze, blur, noise, compression; what the shipped weights
            are trained with) or ``classic`` (scale 0.8-1.25, flips, contrast and brightness: the
            augmentation of the first shipped weights).
    """

    epochs: int = 10
    steps_per_epoch: int = 100
    batch: int = 8
    crop: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    augment: str = "wide"

    def __post_init__(self) -> None:
        require(self, ("epochs", "steps_per_epoch", "batch"), lambda v: 1 <= v <= 1_000_000, "from 1 to 1,000,000")
        if self.augment not in ("wide", "classic"):
            raise ConfigError("augment", f"must be wide or classic, got {self.augment!r}")
        require(self, ("crop",), lambda v: 32 <= v <= 4096 and v % 32 == 0, "a multiple of 32 from 32 to 4096")
        require(self, ("lr",), lambda v: 0 < v <= 10, "in (0, 10]")
        require(self, ("weight_decay",), lambda v: 0 <= v <= 10, "in [0, 10]")
        # torch.manual_seed takes only a seed that fits 64 bits (older builds 32): bound it where both
        # numpy and torch accept it everywhere, as the crop classifier's training does
        require(self, ("seed",), lambda v: 0 <= v <= 2**32 - 1, "from 0 to 4,294,967,295")
        if self.batch * self.crop**2 > MAX_BATCH_PIXELS:
            raise ConfigError("batch", f"{self.batch} crops of {self.crop} px are {self.batch * self.crop**2:,} pixels "
                                       f"a step, more than {MAX_BATCH_PIXELS:,} (memory): give a smaller --batch or "
                                       "--crop")
        if self.batch * (self.crop // 32) ** 2 < 2:
            # the network's 1/32 bottleneck is one pixel a crop: batch norm needs two values a channel
            raise ConfigError("crop", f"crops of {self.crop} px leave one value per channel at the network's "
                                      "bottleneck, which batch normalisation cannot train on: give --crop 64 or more, "
                                      "or --batch 2 or more")


@dataclass(frozen=True, slots=True, eq=False)
class LabelledFrames:
    """Training frames and their labels, one entry per frame; the images come from ``read`` when they
    are needed (a training set rarely fits in memory at once). ``crowdtrack.io.training_data``
    builds one from the MOT layout on disk.

    Attributes:
        names: ``<sequence>/<frame>`` of each frame, for messages.
        points: (N, 2) people's points of each frame, frame px (people hidden under canopies left out).
        read: the RGB uint8 image of frame ``i``.
        altitude_m: each frame's flight altitude, where the sequence has telemetry (None otherwise).
        clutter: (K, 2) head-like clutter of each frame (``crowdtrack sim``'s ``gt/clutter.txt``), or None.
    """

    names: list[str]
    points: list[np.ndarray]
    read: Callable[[int], np.ndarray]
    altitude_m: list[float | None] = field(default_factory=list)
    clutter: list[np.ndarray | None] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.names)


def normalise(rgb: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 normalised."""
    x = (rgb.astype(np.float32) / 255.0 - RGB_MEAN) / RGB_STD
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def _sample(data: LabelledFrames, cfg: TrainConfig, rng: np.random.Generator, cache: dict[int, np.ndarray]
            ) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray]]:
    """One batch of augmented crops, their heatmap targets and points."""
    images, targets, points = [], [], []
    for _ in range(cfg.batch):  # a loop over the crops of a batch
        k = int(rng.integers(len(data)))
        if k not in cache:
            cache[k] = data.read(k)
        img, pts = cache[k], data.points[k]
        c = cfg.crop
        if cfg.augment == "wide":
            img, pts = wide_crop(img, pts, c, rng)
            images.append(normalise(img))
            targets.append(torch.from_numpy(heatmap_target(pts, (c, c), (c // 2, c // 2))))
            points.append(pts)
            continue
        scale = float(rng.uniform(0.8, 1.25))
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
        pts = pts * scale
        h, w = img.shape[:2]
        if h < c or w < c:
            img = cv2.copyMakeBorder(img, 0, max(0, c - h), 0, max(0, c - w), cv2.BORDER_REFLECT)
            h, w = img.shape[:2]
        y0, x0 = int(rng.integers(0, h - c + 1)), int(rng.integers(0, w - c + 1))
        img = img[y0:y0 + c, x0:x0 + c]
        pts = pts - [x0, y0]
        pts = pts[(pts[:, 0] >= 0) & (pts[:, 0] < c) & (pts[:, 1] >= 0) & (pts[:, 1] < c)]
        if rng.random() < 0.5:
            img, pts = img[:, ::-1], np.column_stack([c - 1e-6 - pts[:, 0], pts[:, 1]])
        if rng.random() < 0.5:
            img, pts = img[::-1], np.column_stack([pts[:, 0], c - 1e-6 - pts[:, 1]])
        gain, bias = rng.uniform(0.7, 1.3), rng.uniform(-20, 20)  # colour jitter: contrast, brightness
        img = np.clip(img.astype(np.float32) * gain + bias, 0, 255).astype(np.uint8)
        images.append(normalise(img))
        targets.append(torch.from_numpy(heatmap_target(pts, (c, c), (c // 2, c // 2))))
        points.append(pts)
    return torch.stack(images), torch.stack(targets)[:, None], points


def evaluate(model: DotLite, data: LabelledFrames, device: torch.device) -> tuple[float, float]:
    """(L-mAP, L-AP@10) of the model on whole frames (cropped to multiples of 32)."""
    model.eval()
    gt_f, gt_xy, det_f, det_xy, det_c = [], [], [], [], []
    with torch.inference_mode():
        for i, pts in enumerate(data.points):
            img = data.read(i)
            h, w = (img.shape[0] // 32) * 32, (img.shape[1] // 32) * 32
            logits, _ = model(normalise(img[:h, :w])[None].to(device))
            found = peaks(logits[0].cpu(), (w, h))[0]
            pts = pts[(pts[:, 0] < w) & (pts[:, 1] < h)]
            gt_f.append(np.full(len(pts), i + 1))
            gt_xy.append(pts)
            det_f.append(np.full(len(found), i + 1))
            det_xy.append(found[:, :2])
            det_c.append(found[:, 2])
    cat = np.concatenate
    result = localisation_ap(cat(gt_f), cat(gt_xy).reshape(-1, 2), cat(det_f), cat(det_xy).reshape(-1, 2), cat(det_c))
    return float(np.mean(result.ap)), float(result.at(10.0))


def train(data: LabelledFrames, val: LabelledFrames, cfg: TrainConfig = TrainConfig(), *,
          save: Callable[[str, dict], None], resume: dict | None = None, init: Mapping[str, Any] | None = None,
          log: Callable[[str], None] = print,
          progress: Callable[[int, int, dict[str, float]], None] | None = None) -> dict[str, float]:
    """Train DOT-lite on ``data``, validating on ``val`` after every epoch; returns the validation
    L-mAP and L-AP@10 before training (``before_*``, with ``init``'s weights or the random ones) and of
    the best epoch (``best_*``).

    Args:
        save: called with ``("last", state)`` after every epoch (everything ``resume`` needs) and
            ``("best", state)`` when the epoch's L-mAP is the best so far (the model alone); writing
            them is the caller's job.
        resume: a ``"last"`` state to continue from, exactly.
        init: a DOT-lite checkpoint's state to start from (fine-tuning) instead of random weights;
            the network has its layout (``model_config``), whatever its widths.
    """
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(cfg.seed)
    start_from = resume if resume is not None else init  # its layout, which need not be the default's
    model = DotLite(dot_lite_config(start_from, "the starting weights") if start_from is not None
                    else DotLiteConfig()).to(device)
    if init is not None:
        model.load_state_dict(init["model"])
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.epochs * cfg.steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, total) / total)))
    start, best = 0, -1.0
    report: dict[str, float] = {}
    if resume is not None:
        model.load_state_dict(resume["model"])
        opt.load_state_dict(resume["optimizer"])
        sched.load_state_dict(resume["scheduler"])
        start, best = resume["epoch"] + 1, resume["best"]
        report = {k: float(v) for k, v in resume.get("report", {}).items()}
    else:
        lmap0, ap0 = evaluate(model, val, device)
        report = {"before_lmap": lmap0, "before_ap10": ap0, "best_lmap": lmap0, "best_ap10": ap0}
        log(f"before training: validation L-mAP {lmap0:.1f}, L-AP@10 {ap0:.1f}")
        if init is not None:  # the starting weights are the best so far: training must beat them
            best = lmap0
            save("best", {"model": model.state_dict(), "architecture": "dot-lite",
                          "model_config": asdict(model.config), "epoch": -1, "val_lmap": lmap0, "val_ap10": ap0})
    cache: dict[int, np.ndarray] = {}
    for epoch in range(start, cfg.epochs):
        rng = np.random.default_rng([cfg.seed, epoch])  # each epoch its own stream: resuming repeats it exactly
        torch.manual_seed(cfg.seed * 1000 + epoch)
        model.train()
        for step in range(cfg.steps_per_epoch):
            images, targets, points = _sample(data, cfg, rng, cache)
            logits, _ = model(images.to(device))
            loss, parts = dot_loss(logits, targets.to(device), points, (cfg.crop, cfg.crop), epoch)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            if progress is not None:
                progress(epoch * cfg.steps_per_epoch + step + 1, total, {"loss": float(loss.detach()), **parts})
        lmap, ap10 = evaluate(model, val, device)
        improved = lmap >= best
        best = max(best, lmap)
        if improved:
            report.update(best_lmap=lmap, best_ap10=ap10)
        save("last", {"model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                      "epoch": epoch, "best": best, "config": asdict(cfg), "architecture": "dot-lite",
                      "model_config": asdict(model.config), "val_lmap": lmap, "val_ap10": ap10, "report": report})
        if improved:
            save("best", {"model": model.state_dict(), "architecture": "dot-lite",
                          "model_config": asdict(model.config), "epoch": epoch, "val_lmap": lmap, "val_ap10": ap10})
        log(f"epoch {epoch + 1}/{cfg.epochs}: validation L-mAP {lmap:.1f}, L-AP@10 {ap10:.1f}")
    return report
