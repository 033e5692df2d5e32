"""Training the localiser on frames with point labels, on a CPU (or CUDA when present).

Data: sequence folders in the MOT layout that ``crowdtrack sim --images`` writes and that
DroneCrowd and UP-COUNT-TRACK use once their frames are extracted: ``DIR/<seq>/img1/000001.jpg``
... with ``DIR/<seq>/gt/gt.txt`` (rows with confidence 0, people hidden under canopies, are not
targets). Each step draws random crops (side a multiple of 32) of random frames with flips,
a random scale (0.8 - 1.25) and colour jitter, and trains with the DOT loss (``losses.py``) by
AdamW and a cosine schedule. Every epoch ends with L-mAP and L-AP@10 on the validation
sequences (whole frames) and a checkpoint (model, optimiser, schedule, epoch, random states), from
which ``resume`` continues exactly. Deterministic for a seed on the CPU.

The paper trains with lr 3e-4, batch 8 of whole frames, for up to 100 epochs on a GPU; on two CPU
cores crops and a higher learning rate (2e-3 by default) are what fits in an hour.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from crowdtrack.errors import InputError, require
from crowdtrack.io.mot import read_mot
from crowdtrack.localise.dot_lite import DotLite, DotLiteConfig
from crowdtrack.localise.losses import dot_loss
from crowdtrack.localise.postprocess import heatmap_target, peaks
from crowdtrack.metrics.localisation import localisation_ap

#: Per-channel RGB mean and std the frames are normalised with (DroneCrowd's, spec A1).
RGB_MEAN = np.array([0.38051389, 0.38728308, 0.37517634], np.float32)
RGB_STD = np.array([0.23425215, 0.2339074, 0.24194536], np.float32)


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
    """

    epochs: int = 10
    steps_per_epoch: int = 100
    batch: int = 8
    crop: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0

    def __post_init__(self) -> None:
        require(self, ("epochs", "steps_per_epoch", "batch"), lambda v: v >= 1, ">= 1")
        require(self, ("crop",), lambda v: v >= 32 and v % 32 == 0, "a multiple of 32")
        require(self, ("lr",), lambda v: v > 0, "> 0")


#: Image files a training folder may hold.
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass(frozen=True, slots=True, eq=False)
class LabelledFrames:
    """Frames on disk and their points (frame pixels), one entry per frame."""

    paths: list[Path]
    points: list[np.ndarray]

    @classmethod
    def from_folders(cls, root: Path, skip_last: bool = False, only_last: bool = False) -> LabelledFrames:
        """Every ``<seq>/img1/<frame>.jpg`` (or .jpeg, .png) under ``root`` with its ``gt/gt.txt`` points
        (or all sequences but the last, or only the last: the split ``train`` makes when no
        validation folder is given). This is the MOTChallenge layout in which the authors release
        DroneCrowd and UP-COUNT-TRACK, and which ``crowdtrack sim --images`` writes; image names are
        the 1-based frame numbers of ``gt.txt`` (``000001.jpg``)."""
        seqs = sorted(p.parent for p in Path(root).glob("*/img1"))
        if not seqs:
            raise InputError(root, "no <seq>/img1/ frame folders (render with `crowdtrack sim --images`)")
        if skip_last or only_last:
            if len(seqs) < 2:
                raise InputError(root, "holding out a validation sequence needs two sequences; give --val")
            seqs = seqs[-1:] if only_last else seqs[:-1]
        paths, points = [], []
        for seq in seqs:
            gt = read_mot(seq / "gt" / "gt.txt")
            visible = gt.conf > 0
            frames = sorted(p for p in (seq / "img1").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            by_frame = {int(f): gt.xy[visible & (gt.frame == f)] for f in np.unique(gt.frame)}
            for path in frames:
                if not path.stem.isdigit():
                    raise InputError(path, "image names must be frame numbers like 000001.jpg (gt.txt's frame column)")
                paths.append(path)
                points.append(by_frame.get(int(path.stem), np.zeros((0, 2))))
        return cls(paths, points)

    def __len__(self) -> int:
        return len(self.paths)


def normalise(rgb: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 normalised."""
    x = (rgb.astype(np.float32) / 255.0 - RGB_MEAN) / RGB_STD
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def read_rgb(path: Path) -> np.ndarray:
    """A frame file as RGB uint8."""
    bgr = cv2.imread(str(path))
    if bgr is None:
        raise InputError(path, "not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _sample(data: LabelledFrames, cfg: TrainConfig, rng: np.random.Generator, cache: dict[int, np.ndarray]
            ) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray]]:
    """One batch of augmented crops, their heatmap targets and points."""
    images, targets, points = [], [], []
    for _ in range(cfg.batch):  # a loop over the crops of a batch
        k = int(rng.integers(len(data)))
        if k not in cache:
            cache[k] = read_rgb(data.paths[k])
        img, pts = cache[k], data.points[k]
        scale = float(rng.uniform(0.8, 1.25))
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
        pts = pts * scale
        h, w = img.shape[:2]
        c = cfg.crop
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
        for i, (path, pts) in enumerate(zip(data.paths, data.points, strict=True)):
            img = read_rgb(path)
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


def train(train_dir: Path, val_dir: Path | None, out: Path, cfg: TrainConfig = TrainConfig(),
          resume: Path | None = None, log: Callable[[str], None] = print,
          progress: Callable[[int, int, dict[str, float]], None] | None = None) -> Path:
    """Train DOT-lite; checkpoints go to ``out/last.pt`` each epoch and ``out/best.pt`` (best L-mAP).

    Without ``val_dir`` the last sequence of ``train_dir`` (in name order) is held out for validation.
    """
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(cfg.seed)
    if val_dir is None:
        data = LabelledFrames.from_folders(train_dir, skip_last=True)
        val = LabelledFrames.from_folders(train_dir, only_last=True)
        log(f"validating on the held-out sequence {val.paths[0].parents[1].name}")
    else:
        data, val = LabelledFrames.from_folders(train_dir), LabelledFrames.from_folders(val_dir)
    model = DotLite(DotLiteConfig()).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.epochs * cfg.steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, total) / total)))
    start, best = 0, -1.0
    if resume is not None:
        state = torch.load(resume, map_location=device, weights_only=False)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        start, best = state["epoch"] + 1, state["best"]
    out.mkdir(parents=True, exist_ok=True)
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
        best = max(best, lmap)
        state = {"model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                 "epoch": epoch, "best": best, "config": asdict(cfg), "architecture": "dot-lite",
                 "model_config": asdict(model.config), "val_lmap": lmap, "val_ap10": ap10}
        torch.save(state, out / "last.pt")
        if lmap >= best:
            torch.save({"model": model.state_dict(), "architecture": "dot-lite", "model_config": asdict(model.config),
                        "epoch": epoch, "val_lmap": lmap, "val_ap10": ap10}, out / "best.pt")
        log(f"epoch {epoch + 1}/{cfg.epochs}: validation L-mAP {lmap:.1f}, L-AP@10 {ap10:.1f}")
    return out / "best.pt"
