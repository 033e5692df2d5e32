"""The DOT loss (the authors'): a CenterNet focal term on every head, and a detection term on head 0.

``focal``: positives are the target's 1-pixels, ``log(p) (1 - p)^2``; negatives
``log(1 - p) p^2 (1 - t)^4``; summed and divided by the number of positives.

``detection``: the head-0 peaks (post-processing at a threshold that rises from 0.1 to 0.2 over
the first epochs) are matched to the ground truth greedily by ``s = sigmoid(2.5 - d)`` (a match
needs ``s >= 0.5``, d <= 2.5 px); ``obj`` is the binary cross-entropy of each peak logit against
whether it matched, ``reg`` the mean of ``1 - s`` (1 for an unmatched peak). ``reg`` has no
gradient (the positions come from ``nonzero``): it only shifts the loss, as in the authors' code.

Head 0 counts ``0.25 focal + obj + 2 reg``, heads 1 and 2 their focal term, weighted 1, 1/2, 1/4.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from crowdtrack.localise.postprocess import peak_pixels


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet focal loss (alpha 2, beta 4) summed over the batch, per positive.

    >>> t = torch.zeros(1, 1, 3, 3); t[0, 0, 1, 1] = 1.0
    >>> round(float(focal_loss(torch.zeros(1, 1, 3, 3), t)), 4)
    1.5596
    """
    p = torch.sigmoid(logits.float())
    pos = target >= 1.0
    pos_term = torch.log(p + 1e-6) * (1 - p) ** 2
    neg_term = torch.log(1 - p + 1e-6) * p**2 * (1 - target) ** 4
    n_pos = int(pos.sum())
    total = pos_term[pos].sum() + neg_term[~pos].sum()
    return -total / n_pos if n_pos else -neg_term[~pos].sum()


def detection_loss(logits: torch.Tensor, points: list[np.ndarray], frame_size: tuple[int, int],
                   threshold: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(obj, reg) of the head-0 peaks against each image's ground-truth points (frame pixels)."""
    batch, all_rows, all_cols = peak_pixels(torch.sigmoid(logits.detach().float()), threshold)
    h, w = logits.shape[-2:]
    sx, sy = frame_size[0] / w, frame_size[1] / h
    objs, regs = [], []
    for b in range(logits.shape[0]):  # over the images of a batch
        mine = batch == b
        rows, cols = all_rows[mine], all_cols[mine]
        gt = points[b]
        if len(rows) == 0 or len(gt) == 0:
            objs.append(logits.new_ones(()))
            regs.append(logits.new_ones(()))
            continue
        pred = np.stack([cols.numpy() * sx, rows.numpy() * sy], axis=1)
        score = 1.0 / (1.0 + np.exp(-(2.5 - np.linalg.norm(pred[:, None] - gt[None], axis=2))))
        correct, best = _greedy(score)
        peak_logits = logits[b, 0, rows, cols].float()
        objs.append(F.binary_cross_entropy_with_logits(peak_logits, torch.from_numpy(correct).float()))
        regs.append(logits.new_tensor(float(np.where(correct, 1.0 - best, 1.0).mean())))
    return torch.stack(objs).mean(), torch.stack(regs).mean()


def _greedy(score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """YOLOv7-style de-duplication: candidates (s >= 0.5) by score, one per GT, then one per prediction."""
    p, g = np.nonzero(score >= 0.5)
    correct = np.zeros(score.shape[0], dtype=bool)
    if len(p):
        order = np.argsort(-score[p, g], kind="stable")
        p, g = p[order], g[order]
        _, first_g = np.unique(g, return_index=True)
        p, g = p[np.sort(first_g)], g[np.sort(first_g)]
        _, first_p = np.unique(p, return_index=True)
        correct[p[first_p]] = True
    return correct, score.max(axis=1)


def dot_loss(logits: list[torch.Tensor], target: torch.Tensor, points: list[np.ndarray],
             frame_size: tuple[int, int], epoch: int) -> tuple[torch.Tensor, dict[str, float]]:
    """The total training loss and its parts (for the progress bar)."""
    focal = [focal_loss(lg, target) for lg in logits]
    obj, reg = detection_loss(logits[0], points, frame_size, threshold=min(0.1 + epoch / 25, 0.2))
    head0 = 0.25 * focal[0] + obj + 2.0 * reg
    total = head0 + sum(w * f for w, f in zip((0.5, 0.25), focal[1:], strict=False))
    return total, {"focal": float(focal[0].detach()), "obj": float(obj.detach()), "reg": float(reg)}
