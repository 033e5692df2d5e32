"""Per-frame maximum-score assignment, solved on the sparse graph, with TrackEval's result.

TrackEval solves ``linear_sum_assignment(-score)`` on each frame's dense |gt| x |pred| matrix.
Only the pairs with a positive score can change the result, and they fall apart into many small
connected components (people near each other). Solving each component on its own gives the
same positive pairs whenever the optimum is unique, so:

* a component with one ground-truth or one predicted row is solved by its largest score, for all
  such components of all frames in one vectorised step;
* a larger component is solved by scipy on its sub-matrix (rows and columns in frame order);
* a component that holds two equal scores may have several optima, and then scipy's choice
  depends on the whole matrix: its frame is solved exactly as TrackEval does it, densely.

Ties without any repeated score (a + b = c + d with four different values) are left to the
component solve; they need structured, not measured, input.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from crowdtrack._arrays import unique_ints


def pair_components(gt_row: np.ndarray, pred_row: np.ndarray) -> np.ndarray:
    """Connected component (0 .. C-1) of every pair of the bipartite graph the pairs form.

    >>> pair_components(np.array([0, 0, 5]), np.array([1, 2, 1])).tolist()
    [0, 0, 0]
    """
    if len(gt_row) == 0:
        return np.zeros(0, np.int64)
    g, n_g = _compact(gt_row)
    k, n_k = _compact(pred_row)
    n = n_g + n_k
    order = np.argsort(g, kind="stable")  # usually sorted already: pairs come sorted by gt row
    indptr = np.zeros(n + 1, dtype=np.int64)
    indptr[1:n_g + 1] = np.cumsum(np.bincount(g, minlength=n_g))
    indptr[n_g + 1:] = len(g)
    graph = csr_matrix((np.ones(len(g)), (k[order] + n_g).astype(np.int64), indptr), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    used = np.zeros(n, dtype=bool)
    used[label[g]] = True
    return (np.cumsum(used) - 1)[label[g]].astype(np.int64)


def _compact(nodes: np.ndarray) -> tuple[np.ndarray, int]:
    """Node indices renumbered densely when they are sparse (a few pairs among many rows)."""
    span = int(nodes.max()) + 1
    if span <= 4 * len(nodes):
        return nodes, span
    uniq, inv = np.unique(nodes, return_inverse=True)
    return inv, len(uniq)


def repeated_value_groups(group: np.ndarray, value: np.ndarray, n_groups: int) -> np.ndarray:
    """(n_groups,) bool: groups in which two members share a value.

    >>> repeated_value_groups(np.array([0, 0, 1, 1]), np.array([.5, .5, .5, .7]), 2).tolist()
    [True, False]
    """
    tied = np.zeros(n_groups, dtype=bool)
    sorted_values = np.sort(value)
    repeated = sorted_values[1:][sorted_values[1:] == sorted_values[:-1]]
    if len(repeated) == 0:
        return tied
    cand = np.flatnonzero(np.isin(value, repeated))  # only values repeated anywhere can repeat in a group
    order = cand[np.lexsort((value[cand], group[cand]))]
    g, v = group[order], value[order]
    same = (g[1:] == g[:-1]) & (v[1:] == v[:-1])
    tied[g[1:][same]] = True
    return tied


def max_score_matching(
    gt_row: np.ndarray,
    pred_row: np.ndarray,
    score: np.ndarray,
    gt_frame: np.ndarray,
    pred_frame: np.ndarray,
    tie_key: np.ndarray | None = None,
) -> np.ndarray:
    """Which pairs a per-frame ``linear_sum_assignment(-score)`` keeps.

    Args:
        gt_row, pred_row: (P,) row indices of each pair. A frame with two equal scores in one
            component must be given whole (all its pairs).
        score: (P,) positive scores.
        gt_frame, pred_frame: frame of every ground-truth / predicted row (rows sorted by frame).
        tie_key: values whose repetition inside a component can make two assignments equal
            (default: the scores themselves; CLEAR passes the similarity, see clear.py).

    Returns:
        (P,) bool, True for the pairs of the optimal assignment.

    >>> max_score_matching(np.array([0, 0, 1]), np.array([0, 1, 0]), np.array([.9, .8, .7]),
    ...                    np.array([1, 1]), np.array([1, 1])).tolist()
    [False, True, True]
    """
    matched = np.zeros(len(score), dtype=bool)
    if len(score) == 0:
        return matched
    comp = pair_components(gt_row, pred_row)
    n_comp = int(comp.max()) + 1
    tied = repeated_value_groups(comp, score if tie_key is None else tie_key, n_comp)
    in_dense = np.zeros(len(score), dtype=bool)
    if tied.any():
        pair_frame = gt_frame[gt_row]
        in_dense = np.isin(pair_frame, np.unique(pair_frame[tied[comp]]))
    _solve_groups(matched, ~in_dense, comp, n_comp, gt_row, pred_row, score)
    _solve_dense_frames(matched, in_dense, gt_row, pred_row, score, gt_frame, pred_frame)
    return matched


def solve_groups(group: np.ndarray, gt_row: np.ndarray, pred_row: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Optimal assignment inside each group of pairs, given connected groups with distinct scores.

    The caller vouches that no group holds two equal scores (so each optimum is unique) and that
    the groups do not share rows.

    >>> solve_groups(np.array([0, 0, 1]), np.array([0, 0, 1]), np.array([0, 1, 2]), np.array([.2, .7, .5])).tolist()
    [False, True, True]
    """
    matched = np.zeros(len(score), dtype=bool)
    if len(score):
        _, group = np.unique(group, return_inverse=True)
        _solve_groups(matched, np.ones(len(score), dtype=bool), group, int(group.max()) + 1, gt_row, pred_row, score)
    return matched


def _solve_groups(matched: np.ndarray, mask: np.ndarray, comp: np.ndarray, n_comp: int, gt_row: np.ndarray,
                  pred_row: np.ndarray, score: np.ndarray) -> None:
    """Stars by argmax, small groups by enumeration, the rest by scipy (pairs where ``mask``)."""
    n_g = _distinct_per_group(comp, gt_row, n_comp)
    n_k = _distinct_per_group(comp, pred_row, n_comp)
    star = ((n_g == 1) | (n_k == 1))[comp] & mask
    matched[_argmax_per_group(comp, score, star)] = True
    _solve_components(matched, ~star & mask, comp, gt_row, pred_row, score)


def _distinct_per_group(group: np.ndarray, node: np.ndarray, n_groups: int) -> np.ndarray:
    span = int(node.max()) + 1
    key = unique_ints(group * span + node)
    return np.bincount(key // span, minlength=n_groups)


def _argmax_per_group(group: np.ndarray, value: np.ndarray, mask: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return idx
    best = np.full(int(group[idx].max()) + 1, -np.inf)
    np.maximum.at(best, group[idx], value[idx])
    return idx[value[idx] == best[group[idx]]]  # one per group: scores in a group are distinct here


def local_index(group: np.ndarray, node: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rank of each pair's node among the distinct nodes of its group, and the group sizes."""
    if len(group) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.argsort(group * (int(node.max()) + 1) + node)
    g, n = group[order], node[order]
    new_group = np.concatenate([[True], g[1:] != g[:-1]])
    new_node = new_group | np.concatenate([[True], n[1:] != n[:-1]])
    count = np.cumsum(new_node)
    base = count[np.flatnonzero(new_group)]
    group_start = np.repeat(base, np.diff(np.append(np.flatnonzero(new_group), len(g))))
    local = np.empty(len(g), dtype=np.int64)
    local[order] = count - group_start
    return local, np.diff(np.append(base, count[-1] + 1))


#: Components up to this many rows and columns are solved by enumerating all assignments at once.
SMALL_COMPONENT = 6
_PERMUTATIONS = {k: np.array(list(itertools.permutations(range(k)))) for k in range(2, SMALL_COMPONENT + 1)}


def _solve_components(
    matched: np.ndarray, mask: np.ndarray, comp: np.ndarray, gt_row: np.ndarray, pred_row: np.ndarray, score: np.ndarray
) -> None:
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return
    idx = idx[np.argsort(comp[idx], kind="stable")]
    c = comp[idx]
    r_local, n_rows = local_index(c, gt_row[idx])
    c_local, n_cols = local_index(c, pred_row[idx])
    first = np.concatenate([[True], c[1:] != c[:-1]])
    slot = np.cumsum(first) - 1  # 0 .. number of components - 1, per pair
    size = np.maximum(n_rows, n_cols)
    for k in range(2, SMALL_COMPONENT + 1):
        of_size = size == k
        if of_size.any():
            sel = of_size[slot]
            _solve_small(matched, k, idx[sel], (np.cumsum(of_size) - 1)[slot[sel]], r_local[sel], c_local[sel],
                         int(of_size.sum()), score)
    large = size > SMALL_COMPONENT
    if large.any():
        sel = large[slot]
        _solve_large(matched, idx[sel], (np.cumsum(large) - 1)[slot[sel]], r_local[sel], c_local[sel],
                     n_rows[large], n_cols[large], score)


def _solve_large(matched: np.ndarray, pairs: np.ndarray, comp: np.ndarray, r: np.ndarray, c: np.ndarray,
                 n_rows: np.ndarray, n_cols: np.ndarray, score: np.ndarray) -> None:
    """scipy on each large component; all matrices are filled at once in one flat buffer."""
    cells = n_rows * n_cols
    offset = np.concatenate([[0], np.cumsum(cells)])
    flat = offset[comp] + r * n_cols[comp] + c
    dense = np.zeros(int(offset[-1]))
    dense[flat] = -score[pairs]
    pair_at = np.full(int(offset[-1]), -1, dtype=np.int64)
    pair_at[flat] = pairs
    chosen = []
    for lo, hi, nr, nc in zip(offset[:-1].tolist(), offset[1:].tolist(), n_rows.tolist(), n_cols.tolist(),
                              strict=True):
        rows, cols = linear_sum_assignment(dense[lo:hi].reshape(nr, nc))
        chosen.append(pair_at[lo:hi].reshape(nr, nc)[rows, cols])
    found = np.concatenate(chosen)
    matched[found[found >= 0]] = True


def _solve_small(matched: np.ndarray, k: int, pairs: np.ndarray, comp: np.ndarray, r: np.ndarray, c: np.ndarray,
                 n_comp: int, score: np.ndarray) -> None:
    """Best of all k! assignments of every k x k component at once (a unique optimum is scipy's too)."""
    perms = _PERMUTATIONS[k]
    dense = np.zeros((n_comp, k, k))
    dense[comp, r, c] = score[pairs]
    pair_at = np.full((n_comp, k, k), -1, dtype=np.int64)
    pair_at[comp, r, c] = pairs
    totals = dense[:, np.arange(k)[None, :], perms].sum(axis=2)  # (n_comp, k!)
    best = perms[np.argmax(totals, axis=1)]  # (n_comp, k)
    chosen = pair_at[np.arange(n_comp)[:, None], np.arange(k)[None, :], best].ravel()
    matched[chosen[chosen >= 0]] = True


def _solve_dense_frames(
    matched: np.ndarray,
    mask: np.ndarray,
    gt_row: np.ndarray,
    pred_row: np.ndarray,
    score: np.ndarray,
    gt_frame: np.ndarray,
    pred_frame: np.ndarray,
) -> None:
    """Solve whole frames on the same dense matrix TrackEval builds (zeros off the pairs)."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return
    idx = idx[np.argsort(gt_frame[gt_row[idx]], kind="stable")]
    frames = gt_frame[gt_row[idx]]
    bounds = np.flatnonzero(np.diff(frames)) + 1
    for part in np.split(idx, bounds):
        f = gt_frame[gt_row[part[0]]]
        g0, g1 = np.searchsorted(gt_frame, [f, f + 1])
        k0, k1 = np.searchsorted(pred_frame, [f, f + 1])
        _solve_block(matched, part, gt_row[part] - g0, pred_row[part] - k0, (g1 - g0, k1 - k0), score)


def _solve_block(
    matched: np.ndarray, part: np.ndarray, r: np.ndarray, c: np.ndarray, shape: tuple[int, int], score: np.ndarray
) -> None:
    """``linear_sum_assignment(-M)`` on the matrix M holding ``score[part]`` at ``(r, c)``, zeros elsewhere."""
    dense = np.zeros(shape)
    dense[r, c] = score[part]
    pair_at = np.full(shape, -1, dtype=np.int64)
    pair_at[r, c] = part
    rows, cols = linear_sum_assignment(-dense)
    chosen = pair_at[rows, cols]
    matched[chosen[chosen >= 0]] = True
