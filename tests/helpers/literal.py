"""Literal, loop-by-loop ports of the DroneCrowd toolkit (metrics.md sections 7.3 and 10), for cross-checks."""

from __future__ import annotations

import math

import numpy as np

from crowdtrack.types import MotTable


def _voc(rec: list[float], prec: list[float]) -> float:
    mrec = [0.0] + rec + [1.0]
    mpre = [0.0] + prec + [0.0]
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    return sum((mrec[i] - mrec[i - 1]) * mpre[i] for i in range(1, len(mrec)) if mrec[i] != mrec[i - 1])


def track_ap(videos: list[tuple[MotTable, MotTable]], thr: float, ratio: float) -> float:
    """evaluateTrackA + calcAP + VOCap for one distance and one matched-ratio threshold."""
    confs: list[float] = []
    tps: list[int] = []
    n_total = 0
    for gt, pred in videos:
        gt_tracks: dict[int, dict[int, tuple[float, float]]] = {}
        for f, i, b in zip(gt.frame.tolist(), gt.id.tolist(), gt.box.tolist(), strict=True):
            x, y, w, h = b
            gt_tracks.setdefault(i, {})[f] = ((x + ((x + w) - 1)) / 2, (y + ((y + h) - 1)) / 2)
        gts = list(gt_tracks.values())  # insertion order = first appearance (rows are frame-sorted)
        n_total += len(gts)
        pr_tracks: dict[int, dict[int, tuple[float, float]]] = {}
        pr_conf: dict[int, list[float]] = {}
        for f, i, b, c in zip(pred.frame.tolist(), pred.id.tolist(), pred.box.tolist(), pred.conf.tolist(),
                              strict=True):
            x, y, w, h = b
            pr_tracks.setdefault(i, {})[f] = ((x + ((x + w) - 1)) / 2, (y + ((y + h) - 1)) / 2)
            pr_conf.setdefault(i, []).append(c)
        ids = sorted(pr_tracks)
        mean = [sum(pr_conf[i]) / len(pr_conf[i]) for i in ids]
        order = sorted(range(len(ids)), key=lambda m: -mean[m])  # stable
        taken = [False] * len(gts)
        for m in order:
            tr = pr_tracks[ids[m]]
            best, best_ov = -1, -1.0
            for n, g in enumerate(gts):
                if taken[n]:
                    continue
                matched = sum(1 for f, p in tr.items() if f in g and math.dist(p, g[f]) <= thr)
                ov = matched / len(set(tr) | set(g))
                if ov >= ratio and ov > best_ov:
                    best, best_ov = n, ov
            confs.append(mean[m])
            if best >= 0:
                taken[best] = True
                tps.append(1)
            else:
                tps.append(0)
    order = sorted(range(len(confs)), key=lambda i: -confs[i])
    tp = fp = 0
    rec, prec = [], []
    for i in order:
        tp += tps[i]
        fp += 1 - tps[i]
        rec.append(tp / n_total)
        prec.append(tp / (tp + fp))
    return _voc(rec, prec) * 100


def loc_ap(frames: list[tuple[np.ndarray, np.ndarray, np.ndarray]], d: float) -> float:
    """Greedy per-frame point matching then VOC AP (frames: (gt_xy, det_xy, det_conf))."""
    pool: list[tuple[float, int]] = []
    n_gt = 0
    for gt_xy, det_xy, conf in frames:
        n_gt += len(gt_xy)
        taken = [False] * len(gt_xy)
        for j in sorted(range(len(det_xy)), key=lambda j: -conf[j]):
            best, best_d = -1, math.inf
            for n in range(len(gt_xy)):
                dist = math.dist(det_xy[j], gt_xy[n])
                if not taken[n] and dist <= d and dist < best_d:
                    best, best_d = n, dist
            if best >= 0:
                taken[best] = True
            pool.append((float(conf[j]), int(best >= 0)))
    order = sorted(range(len(pool)), key=lambda i: -pool[i][0])
    tp = fp = 0
    rec, prec = [], []
    for i in order:
        tp += pool[i][1]
        fp += 1 - pool[i][1]
        rec.append(tp / max(1, n_gt))
        prec.append(tp / max(1, tp + fp))
    return _voc(rec, prec) * 100
