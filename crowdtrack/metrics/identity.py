"""Identity metrics (IDF1, IDP, IDR; Ristani et al. 2016) as TrackEval computes them.

TrackEval solves a (G + K) x (G + K) assignment; its optimum is the maximum-weight matching of
ground-truth to predicted ids by the number of frames in which they are "potential matches",
and IDTP is that weight. Here that matching is solved directly, one connected component of
the co-occurrence graph at a time. The optimum's weight is unique, so the result is exact
whichever optimum a solver picks.

With the paper's ``THRESHOLD 0.0`` every pair present in the same frame is a potential match,
whatever the distance (``docs/evaluation.md``, "IDF1"): IDF1 then ignores position, which is why the
paper does not report it and crowdtrack prints it only beside the paper's columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components

from crowdtrack._arrays import common_counts, presence_bits
from crowdtrack.metrics._data import SequenceData
from crowdtrack.metrics.similarity import PairSet


@dataclass(frozen=True, slots=True)
class IdentityResult:
    """IDTP / IDFN / IDFP counts and the scores derived from them."""

    IDTP: int
    IDFN: int
    IDFP: int

    @property
    def IDF1(self) -> float:
        """``IDTP / max(1, IDTP + (IDFP + IDFN) / 2)``."""
        return self.IDTP / max(1.0, self.IDTP + 0.5 * self.IDFP + 0.5 * self.IDFN)

    @property
    def IDR(self) -> float:
        """``IDTP / max(1, IDTP + IDFN)``."""
        return self.IDTP / max(1.0, self.IDTP + self.IDFN)

    @property
    def IDP(self) -> float:
        """``IDTP / max(1, IDTP + IDFP)``."""
        return self.IDTP / max(1.0, self.IDTP + self.IDFP)


def potential_matches(data: SequenceData, pairs: PairSet | None, threshold: float) -> np.ndarray | csr_matrix:
    """(G, K) count of frames in which gt id g and predicted id k are potential matches.

    With ``THRESHOLD 0`` that is every frame both are present in: a dense count from frame
    bitsets (no BLAS product, whose worker threads would compete with parallel evaluations).
    Above 0, a sparse count of the admissible pairs.

    # ref: trackeval/metrics/identity.py:48-55 (similarity >= THRESHOLD, no eps)
    """
    shape = (data.num_gt_ids, data.num_pred_ids)
    if threshold <= 0.0:
        gt_bits = presence_bits(data.gt_id, data.gt.frame, shape[0], data.num_frames)
        pred_bits = presence_bits(data.pred_id, data.pred.frame, shape[1], data.num_frames)
        return common_counts(gt_bits, pred_bits).astype(np.float64)
    if pairs is None:
        raise ValueError("a threshold above 0 needs the similarity pairs")
    ok = pairs.sim >= threshold
    gid, kid = data.gt_id[pairs.gt_row[ok]], data.pred_id[pairs.pred_row[ok]]
    return coo_matrix((np.ones(len(gid)), (gid, kid)), shape=shape).tocsr()


def max_weight_matching_value(weights: np.ndarray | csr_matrix) -> float:
    """Total weight of a maximum-weight bipartite matching (weights >= 0).

    A dense matrix is solved whole; a sparse one per connected component.
    """
    if isinstance(weights, np.ndarray):
        rows, cols = linear_sum_assignment(weights, maximize=True)
        return float(weights[rows, cols].sum())
    weights = weights.tocoo()
    keep = weights.data > 0
    r, c, w = weights.row[keep], weights.col[keep], weights.data[keep]
    if len(w) == 0:
        return 0.0
    n_r, n_c = weights.shape
    graph = coo_matrix((np.ones(len(w)), (r, c + n_r)), shape=(n_r + n_c,) * 2)
    _, label = connected_components(graph, directed=False)
    comp = label[r]
    order = np.argsort(comp, kind="stable")
    bounds = np.flatnonzero(np.diff(comp[order])) + 1
    total = 0.0
    for part in np.split(order, bounds):
        if len(part) == 1:
            total += float(w[part[0]])
            continue
        rows, ri = np.unique(r[part], return_inverse=True)
        cols, ci = np.unique(c[part], return_inverse=True)
        dense = np.zeros((len(rows), len(cols)))
        dense[ri, ci] = w[part]
        a, b = linear_sum_assignment(dense, maximize=True)
        total += float(dense[a, b].sum())
    return total


def compute_identity(data: SequenceData, pairs: PairSet | None, threshold: float = 0.0) -> IdentityResult:
    """Identity metrics of one sequence (``threshold``: TrackEval's ``THRESHOLD``, paper 0.0).

    >>> from crowdtrack.types import MotTable
    >>> gt = MotTable.from_points(np.array([1, 2]), np.array([1, 1]), np.zeros((2, 2)), np.ones(2))
    >>> pr = MotTable.from_points(np.array([1, 2]), np.array([1, 2]), np.zeros((2, 2)), np.ones(2))
    >>> compute_identity(SequenceData.from_tables(gt, pr, 2), None).IDF1
    0.5
    """
    n_gt, n_pred = len(data.gt), len(data.pred)
    if n_pred == 0:
        return IdentityResult(0, n_gt, 0)
    if n_gt == 0:
        return IdentityResult(0, 0, n_pred)
    idtp = int(round(max_weight_matching_value(potential_matches(data, pairs, threshold))))
    return IdentityResult(IDTP=idtp, IDFN=n_gt - idtp, IDFP=n_pred - idtp)
