"""HOTA (Luiten et al., IJCV 2021) exactly as TrackEval 1.3.0 computes it, on sparse pairs.

The paper reports ``HOTA(0)``, the HOTA at the lowest alpha (0.05), on the IoU of 20 x 20 boxes,
averaged over sequences (see :func:`crowdtrack.metrics.evaluate.paper_table`). The same function
with a point-distance similarity gives the point HOTA we recommend (``docs/evaluation.md``, "Point HOTA").

Bit-for-bit care: TrackEval's global alignment score divides by per-frame row and column sums of
the dense similarity matrix. numpy sums a row pairwise and a column sequentially (a single column
pairwise), so those sums are formed here the same way, which keeps every score identical to
TrackEval's and so every tie in its Hungarian solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdtrack._arrays import unique_inverse
from crowdtrack.metrics._assign import max_score_matching
from crowdtrack.metrics._data import SequenceData
from crowdtrack.metrics.similarity import EPS, PairSet

#: ``np.arange(0.05, 0.99, 0.05)``: TrackEval's 19 localisation thresholds.
ALPHAS = np.arange(0.05, 0.99, 0.05)


@dataclass(frozen=True, slots=True, eq=False)
class HOTAResult:
    """HOTA curves over :data:`ALPHAS` (each (19,)) and the counts behind them.

    ``hota0`` is the value the paper reports per sequence.
    """

    HOTA: np.ndarray
    DetA: np.ndarray
    AssA: np.ndarray
    DetRe: np.ndarray
    DetPr: np.ndarray
    AssRe: np.ndarray
    AssPr: np.ndarray
    LocA: np.ndarray
    OWTA: np.ndarray
    TP: np.ndarray
    FN: np.ndarray
    FP: np.ndarray

    @property
    def hota0(self) -> float:
        """HOTA at alpha = 0.05."""
        return float(self.HOTA[0])


def _final(tp: np.ndarray, fn: np.ndarray, fp: np.ndarray, ass: dict[str, np.ndarray], loca: np.ndarray) -> HOTAResult:
    # ref: trackeval/metrics/hota.py:170-183 (_compute_final_fields)
    det_re = tp / np.maximum(1, tp + fn)
    det_pr = tp / np.maximum(1, tp + fp)
    det_a = tp / np.maximum(1, tp + fn + fp)
    return HOTAResult(
        HOTA=np.sqrt(det_a * ass["AssA"]),
        DetA=det_a,
        AssA=ass["AssA"],
        DetRe=det_re,
        DetPr=det_pr,
        AssRe=ass["AssRe"],
        AssPr=ass["AssPr"],
        LocA=loca,
        OWTA=np.sqrt(det_re * ass["AssA"]),
        TP=tp,
        FN=fn,
        FP=fp,
    )


def compute_hota(data: SequenceData, pairs: PairSet) -> HOTAResult:
    """HOTA of one sequence.

    Args:
        data: the prepared sequence.
        pairs: same-frame (gt row, pred row) pairs with similarity > 0 (IoU or point similarity).

    Returns:
        The per-alpha curves and counts.

    >>> from crowdtrack.types import MotTable
    >>> t = MotTable.from_points(np.array([1, 2]), np.array([1, 1]), np.array([[5., 5.], [6., 5.]]), np.ones(2))
    >>> from crowdtrack.metrics.similarity import box_iou_pairs
    >>> d = SequenceData.from_tables(t, t, num_frames=2)
    >>> compute_hota(d, box_iou_pairs(t.frame, t.box, t.frame, t.box)).hota0
    1.0
    """
    n_alpha = len(ALPHAS)
    zeros = np.zeros(n_alpha)
    n_gt, n_pred = len(data.gt), len(data.pred)
    if n_gt == 0 or n_pred == 0:  # ref: trackeval/metrics/hota.py:39-49
        ass = {"AssA": zeros, "AssRe": zeros, "AssPr": zeros}
        return _final(zeros, np.full(n_alpha, float(n_gt)), np.full(n_alpha, float(n_pred)), ass, np.ones(n_alpha))

    gt_count = np.bincount(data.gt_id, minlength=data.num_gt_ids).astype(float)
    trk_count = np.bincount(data.pred_id, minlength=data.num_pred_ids).astype(float)
    g, k, sim = pairs.gt_row, pairs.pred_row, pairs.sim
    gid, kid = data.gt_id.take(g), data.pred_id.take(k)  # take: cheaper than fancy indexing

    # ref: trackeval/metrics/hota.py:56-69 (normalised potential matches per timestep)
    row_sum, col_sum = _frame_sums(data, pairs)
    denom = col_sum.take(k) + row_sum.take(g) - sim
    jac = np.divide(sim, denom, out=np.zeros_like(sim), where=denom > 0 + EPS)
    key = gid * data.num_pred_ids + kid
    uniq, inv = unique_inverse(key, data.num_gt_ids * data.num_pred_ids)
    pmc = np.bincount(inv, weights=jac, minlength=len(uniq))  # summed in frame order, as TrackEval
    # ref: trackeval/metrics/hota.py:72 (global alignment score)
    gas = pmc / (gt_count[uniq // data.num_pred_ids] + trk_count[uniq % data.num_pred_ids] - pmc)
    score = gas.take(inv) * sim

    matched = max_score_matching(g, k, score, data.gt.frame, data.pred.frame)
    m_sim, m_key = sim.compress(matched), key.compress(matched)
    # ref: trackeval/metrics/hota.py:96-120. A matched pair is a TP at every alpha <= sim + eps;
    # the thresholds are nested, so per-alpha match counts are reverse cumulative sums.
    passes = np.searchsorted(ALPHAS - EPS, m_sim, side="right")  # number of alphas the pair passes
    keys, inv = unique_inverse(m_key, data.num_gt_ids * data.num_pred_ids)
    hist = np.bincount(inv * (n_alpha + 1) + passes, minlength=len(keys) * (n_alpha + 1))
    mc = np.cumsum(hist.reshape(len(keys), n_alpha + 1)[:, ::-1], axis=1)[:, ::-1][:, 1:].astype(float)
    tp = mc.sum(axis=0)
    loca = np.cumsum(np.bincount(passes, weights=m_sim, minlength=n_alpha + 1)[::-1])[::-1][1:]  # passes > a
    gc = gt_count[keys // data.num_pred_ids][:, None]
    tc = trk_count[keys % data.num_pred_ids][:, None]
    denom_tp = np.maximum(1, tp)
    ass_a = np.sum(mc * (mc / np.maximum(1, gc + tc - mc)), axis=0) / denom_tp
    ass_re = np.sum(mc * (mc / np.maximum(1, gc)), axis=0) / denom_tp
    ass_pr = np.sum(mc * (mc / np.maximum(1, tc)), axis=0) / denom_tp
    loca = np.maximum(1e-10, loca) / np.maximum(1e-10, tp)
    ass = {"AssA": ass_a, "AssRe": ass_re, "AssPr": ass_pr}
    return _final(tp, n_gt - tp, n_pred - tp, ass, loca)


def _frame_sums(data: SequenceData, pairs: PairSet) -> tuple[np.ndarray, np.ndarray]:
    """Per-row and per-column sums of each frame's dense similarity matrix, as numpy forms them.

    A sum of at most two non-zero terms does not depend on the order of addition; rows (and
    single-column frames) with three or more are re-summed on dense rows of the frame's width.
    """
    g, k, sim = pairs.gt_row, pairs.pred_row, pairs.sim
    n_gt, n_pred = len(data.gt), len(data.pred)
    row_sum = np.bincount(g, weights=sim, minlength=n_gt)
    col_sum = np.bincount(k, weights=sim, minlength=n_pred)  # sequential over rows: numpy's axis-0 order
    gt_start, pred_start = data.frame_bounds()
    frame = data.gt.frame.take(g)
    width = np.diff(pred_start).take(frame)

    per_row = np.bincount(g, minlength=n_gt)
    redo = np.flatnonzero(per_row.take(g) >= 3)
    redo = redo.take(np.argsort(width.take(redo), kind="stable"))  # grouped by width, pair order kept
    for part in np.split(redo, np.flatnonzero(np.diff(width.take(redo))) + 1) if len(redo) else []:
        rows_of_part = g.take(part)  # sorted: pairs are in gt-row order
        first = np.concatenate([[True], rows_of_part[1:] != rows_of_part[:-1]])
        dense = np.zeros((int(first.sum()), int(width[part[0]])))
        dense[np.cumsum(first) - 1, k.take(part) - pred_start.take(frame.take(part))] = sim.take(part)
        row_sum[rows_of_part.compress(first)] = dense.sum(1)

    per_col = np.bincount(k, minlength=n_pred)
    redo = np.flatnonzero((per_col.take(k) >= 3) & (width == 1))  # a (R, 1) matrix is summed pairwise
    redo = redo[np.argsort(k[redo], kind="stable")]
    for part in np.split(redo, np.flatnonzero(np.diff(k[redo])) + 1) if len(redo) else []:
        f = frame[part[0]]
        dense = np.zeros(int(gt_start[f + 1] - gt_start[f]))
        dense[g[part] - gt_start[f]] = sim[part]
        col_sum[k[part[0]]] = dense.sum()
    return row_sum, col_sum
