"""Training the crop classifier (``crowdtrack train classifier``), the paper's way.

Samples (section "Additional classification steps" of the paper): positives are crops at the
annotated points, negatives the same number of background points per frame chosen to be spread
out over the image (one jittered candidate per cell of a grid, those too close to a person
dropped, a random subset kept: far apart by construction, without an iterative farthest-point
search). Beyond the paper, with ``hard_negatives`` the head-like clutter a sequence lists in
``gt/clutter.txt`` (``crowdtrack sim`` writes it) is added to the negatives: random background
seldom falls on the clutter a detector fires on, which is what the classifier must reject.
Crops are cut exactly as the tracker cuts them (``classify.crops``: half-side 1.5 object radii,
the radius from the altitude, 48 x 48). Binary cross-entropy, Adam with learning rate
5e-4 (the paper's). Reported as the paper reports it: accuracy per class (background, person)
and overall, on held-out sequences.

The altitude of a frame comes from the sequence's ``telemetry.csv`` (``crowdtrack sim`` writes
one; column ``alt_m``) when there is one, else the radius is 10 px (DroneCrowd's 100 m).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from crowdtrack.errors import InputError, require
from crowdtrack.localise.train import LabelledFrames
from crowdtrack.track.assign import gated_pairs
from crowdtrack.track.classify import CropClassifier, CropNet, crops, object_radius

#: The largest random seed training takes: 2**32 - 1, the most numpy and torch both accept everywhere.
MAX_SEED = 2**32 - 1


@dataclass(frozen=True, slots=True)
class ClassifierTrainConfig:
    """Knobs of ``train_classifier``.

    Attributes:
        epochs: passes over the training crops.
        batch: crops per optimiser step.
        lr: Adam's learning rate (the paper's 5e-4).
        every: use every this-th frame of each sequence (consecutive frames repeat the same people).
        per_frame: at most this many people per frame (and as many negatives).
        clearance_radii: a negative lies at least this many object radii from every person.
        hard_negatives: also take the points of ``<seq>/gt/clutter.txt`` as negatives (up to
            ``per_frame``), when the sequence has one.
        seed: random seed (sampling, initial weights, batch order).
    """

    epochs: int = 10
    batch: int = 128
    lr: float = 5e-4
    every: int = 5
    per_frame: int = 200
    clearance_radii: float = 2.0
    hard_negatives: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        require(self, ("epochs", "every", "per_frame"), lambda v: 1 <= v <= 1_000_000, "from 1 to 1,000,000")
        require(self, ("batch",), lambda v: 1 <= v <= 65_536, "from 1 to 65,536 crops")
        require(self, ("lr",), lambda v: 0 < v <= 10, "in (0, 10]")
        require(self, ("clearance_radii",), lambda v: 0 < v <= 1000, "in (0, 1000]")
        # numpy's generators take any seed >= 0, but torch.manual_seed only one that fits 64 bits (and older
        # numpy and torch builds 32): bound it where both accept it on every platform.
        require(self, ("seed",), lambda v: 0 <= v <= MAX_SEED, f"from 0 to {MAX_SEED:,}")


def spread_negatives(people: np.ndarray, width: int, height: int, count: int, clearance: float,
                     rng: np.random.Generator) -> np.ndarray:
    """Up to ``count`` background points spread over the image, at least ``clearance`` px from ``people``.

    >>> pts = spread_negatives(np.array([[50.0, 50.0]]), 100, 100, 20, 10.0, np.random.default_rng(0))
    >>> len(pts), bool((np.hypot(*(pts - 50.0).T) >= 10.0).all())
    (20, True)
    """
    if count <= 0:
        return np.zeros((0, 2))
    cell = math.sqrt(width * height / (4.0 * count))  # about four candidates per wanted point
    nx, ny = max(1, math.ceil(width / cell)), max(1, math.ceil(height / cell))
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
    candidates = (np.column_stack([gx.ravel(), gy.ravel()]) + rng.random((nx * ny, 2))) * cell
    candidates = candidates[(candidates[:, 0] < width) & (candidates[:, 1] < height)]
    if len(people):
        near, _, _ = gated_pairs(candidates, np.full(len(candidates), clearance), people)
        keep = np.ones(len(candidates), dtype=bool)
        keep[near] = False
        candidates = candidates[keep]
    if len(candidates) > count:
        candidates = candidates[rng.choice(len(candidates), count, replace=False)]
    return candidates


def collect(frames: LabelledFrames, cfg: ClassifierTrainConfig, rng: np.random.Generator
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 crops (N, 3, 48, 48) and labels (N,) of every ``cfg.every``-th frame: people, then background."""
    images, labels = [], []
    for index in range(0, len(frames), cfg.every):
        people = frames.points[index]
        alt = frames.altitude_m[index] if frames.altitude_m else None
        clutter = frames.clutter[index] if cfg.hard_negatives and frames.clutter else None
        radius = object_radius(alt)
        image = frames.read(index)
        if len(people) > cfg.per_frame:
            people = people[rng.choice(len(people), cfg.per_frame, replace=False)]
        background = spread_negatives(frames.points[index], image.shape[1], image.shape[0], len(people),
                                      cfg.clearance_radii * radius, rng)
        if clutter is not None:
            hard = clutter
            if len(hard) > cfg.per_frame:
                hard = hard[rng.choice(len(hard), cfg.per_frame, replace=False)]
            background = np.concatenate([background, hard])
        points = np.concatenate([people, background])
        if len(points) == 0:
            continue
        images.append((crops(image, points, radius) * 255.0).round().to(torch.uint8))
        labels.append(torch.cat([torch.ones(len(people)), torch.zeros(len(background))]))
    if not images:
        raise InputError(frames.names[0].split("/")[0] if frames.names else "data", "no points to train on")
    return torch.cat(images), torch.cat(labels)


def accuracy(classifier: CropClassifier, images: torch.Tensor, labels: torch.Tensor) -> dict[str, float]:
    """Accuracy per class at probability 0.5, as the paper reports it."""
    with torch.inference_mode():
        prob = torch.cat([torch.sigmoid(classifier.net(images[i:i + 4096].float() / 255.0))
                          for i in range(0, len(images), 4096)])
    right = (prob > 0.5) == (labels > 0.5)
    person, background = labels > 0.5, labels < 0.5
    return {"background": float(right[background].float().mean()) if background.any() else float("nan"),
            "person": float(right[person].float().mean()) if person.any() else float("nan"),
            "total": float(right.float().mean()), "crops": int(len(labels))}


def train_classifier(train_frames: LabelledFrames, val_frames: LabelledFrames,
                     cfg: ClassifierTrainConfig = ClassifierTrainConfig(), source: str = "",
                     log: Callable[[str], None] = print, init: CropClassifier | None = None
                     ) -> tuple[CropClassifier, dict[str, float]]:
    """Train on ``train_frames``, validate on ``val_frames``; return the classifier (its ``source``
    names where it will be saved) and its validation accuracy.

    ``init`` fine-tunes a copy of that classifier instead of training from random weights (in its
    own channel order: the authors' weights see BGR crops); the report then also holds the
    validation accuracy before training (``before_total``, ``before_person``, ``before_background``).
    """
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    x, y = collect(train_frames, cfg, rng)
    vx, vy = collect(val_frames, cfg, rng)
    log(f"training crops: {len(y)} ({int(y.sum())} people), validation crops: {len(vy)}")
    before: dict[str, float] = {}
    if init is not None:
        classifier = CropClassifier(copy.deepcopy(init.net), init.channels, source)
        if init.channels == "bgr":  # the crops are cut in RGB
            x, vx = x.flip(1), vx.flip(1)
        before = {f"before_{k}": v for k, v in accuracy(classifier, vx, vy).items() if k != "crops"}
        log(f"before training: validation accuracy background {before['before_background']:.3f} person "
            f"{before['before_person']:.3f} total {before['before_total']:.3f}")
    else:
        classifier = CropClassifier(CropNet(), "rgb", source)
    optimiser = torch.optim.Adam(classifier.net.parameters(), lr=cfg.lr)
    generator = torch.Generator().manual_seed(cfg.seed)
    for epoch in range(cfg.epochs):
        classifier.net.train()
        order = torch.randperm(len(y), generator=generator)
        total = 0.0
        for start in range(0, len(y), cfg.batch):
            pick = order[start:start + cfg.batch]
            loss = F.binary_cross_entropy_with_logits(classifier.net(x[pick].float() / 255.0), y[pick])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(pick)
        classifier.net.eval()
        report = accuracy(classifier, vx, vy)
        log(f"epoch {epoch + 1}: loss {total / len(y):.4f}, validation accuracy background "
            f"{report['background']:.3f} person {report['person']:.3f} total {report['total']:.3f}")
    classifier.net.eval()
    return classifier, {**accuracy(classifier, vx, vy), **before}
