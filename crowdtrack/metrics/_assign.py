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
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components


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
    graph = csr_matrix((np.ones(len(g)), (k.take(order) + n_g).astype(np.int64), indptr), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    label_of_pair = label.take(g)
    used = np.zeros(n, dtype=bool)
    used[label_of_pair] = True
    return (np.cumsum(used) - 1).take(label_of_pair).astype(np.int64)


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


@dataclass(frozen=True, slots=True, eq=False)
class PairGraph:
    """Connected components of a set of pairs, and each component's layout as a small matrix.

    Attributes:
        comp: (P,) component of each pair, 0 .. C-1.
        local_row, local_col: (P,) row / column of each pair inside its component's matrix
            (rows and columns in increasing index order, as in the frame's matrix).
        n_rows, n_cols: (C,) matrix shape of each component.
    """

    comp: np.ndarray
    local_row: np.ndarray
    local_col: np.ndarray
    n_rows: np.ndarray
    n_cols: np.ndarray

    @classmethod
    def build(cls, gt_row: np.ndarray, pred_row: np.ndarray) -> PairGraph:
        """The graph of the pairs (gt_row[i], pred_row[i]).

        >>> PairGraph.build(np.array([0, 0, 5]), np.array([1, 2, 3])).n_rows.tolist()
        [1, 1]
        """
        comp = pair_components(gt_row, pred_row)
        n_comp = int(comp.max()) + 1 if len(comp) else 0
        local_row, n_rows = local_index(comp, gt_row, n_comp)
        local_col, n_cols = local_index(comp, pred_row, n_comp)
        return cls(comp, local_row, local_col, n_rows, n_cols)

    @property
    def n_comp(self) -> int:
        """Number of components."""
        return len(self.n_rows)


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
    graph = PairGraph.build(gt_row, pred_row)
    comp = graph.comp
    tied = repeated_value_groups(comp, score if tie_key is None else tie_key, graph.n_comp)
    in_dense = np.zeros(len(score), dtype=bool)
    if tied.any():
        pair_frame = gt_frame[gt_row]
        in_dense = np.isin(pair_frame, np.unique(pair_frame[tied[comp]]))
    star = ((graph.n_rows == 1) | (graph.n_cols == 1))[comp] & ~in_dense
    matched[_argmax_per_group(comp, score, star)] = True
    _solve_components(matched, ~star & ~in_dense, graph, score)
    _solve_dense_frames(matched, in_dense, gt_row, pred_row, score, gt_frame, pred_frame)
    return matched


def _argmax_per_group(group: np.ndarray, value: np.ndarray, mask: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return idx
    group, value = group.take(idx), value.take(idx)
    best = np.full(int(group.max()) + 1, -np.inf)
    np.maximum.at(best, group, value)
    return idx.compress(value == best.take(group))  # one per group: scores in a group are distinct here


def local_index(comp: np.ndarray, node: np.ndarray, n_comp: int) -> tuple[np.ndarray, np.ndarray]:
    """Rank of each pair's node among the nodes of its component, and the node count of each component.

    A node (a row or a column) lies in one component only, so the ranks are found by sorting the
    distinct nodes, not the pairs.

    >>> local_index(np.array([0, 0, 1, 0]), np.array([7, 3, 5, 7]), 2)[0].tolist()
    [1, 0, 0, 1]
    """
    if len(node) == 0:
        return np.zeros(0, np.int64), np.zeros(n_comp, np.int64)
    index, n_nodes = _compact(node)
    comp_of_node = np.full(n_nodes, -1)
    comp_of_node[index] = comp
    nodes = np.flatnonzero(comp_of_node >= 0)
    c = comp_of_node.take(nodes)
    order = np.argsort(c, kind="stable")  # grouped by component, in node order inside each
    count = np.bincount(c, minlength=n_comp)
    start = np.cumsum(count) - count
    rank = np.zeros(n_nodes, np.int64)
    rank[nodes.take(order)] = np.arange(len(nodes)) - start.take(c.take(order))
    return rank.take(index), count


#: Components up to this many rows and columns are solved by enumerating all assignments at once.
SMALL_COMPONENT = 5
_PERMUTATIONS = {k: np.array(list(itertools.permutations(range(k)))) for k in range(2, SMALL_COMPONENT + 1)}


def _solve_components(matched: np.ndarray, mask: np.ndarray, graph: PairGraph, score: np.ndarray) -> None:
    """Small components by enumeration, large ones by scipy (the pairs where ``mask``, whole components)."""
    size = np.maximum(graph.n_rows, graph.n_cols)
    selected = np.zeros(graph.n_comp, dtype=bool)
    selected[graph.comp[mask]] = True

    def pairs_of(chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pairs of the chosen components, their component's rank among those, row and column."""
        pairs = np.flatnonzero(chosen.take(graph.comp) & mask)
        comp = (np.cumsum(chosen) - 1).take(graph.comp.take(pairs))
        return pairs, comp, graph.local_row.take(pairs), graph.local_col.take(pairs)

    for k in range(2, SMALL_COMPONENT + 1):
        of_size = selected & (size == k)
        if of_size.any():
            _solve_small(matched, k, *pairs_of(of_size), int(of_size.sum()), score)
    large = selected & (size > SMALL_COMPONENT)
    if large.any():
        _solve_large(matched, *pairs_of(large), graph.n_rows[large], graph.n_cols[large], score)


def _solve_large(matched: np.ndarray, pairs: np.ndarray, comp: np.ndarray, r: np.ndarray, c: np.ndarray,
                 n_rows: np.ndarray, n_cols: np.ndarray, score: np.ndarray) -> None:
    """scipy on each large component; all matrices are filled at once in one flat buffer."""
    cells = n_rows * n_cols
    offset = np.concatenate([[0], np.cumsum(cells)])
    flat = offset.take(comp) + r * n_cols.take(comp) + c
    dense = np.zeros(int(offset[-1]))
    dense[flat] = -score.take(pairs)
    pair_at = np.full(int(offset[-1]), -1, dtype=np.int64)
    pair_at[flat] = pairs
    cells_chosen = []
    for lo, hi, nr, nc in zip(offset[:-1].tolist(), offset[1:].tolist(), n_rows.tolist(), n_cols.tolist(),
                              strict=True):
        rows, cols = linear_sum_assignment(dense[lo:hi].reshape(nr, nc))
        cells_chosen.append(rows * nc + cols + lo)
    found = pair_at.take(np.concatenate(cells_chosen))
    matched[found[found >= 0]] = True


def _solve_small(matched: np.ndarray, k: int, pairs: np.ndarray, comp: np.ndarray, r: np.ndarray, c: np.ndarray,
                 n_comp: int, score: np.ndarray) -> None:
    """Best of all k! assignments of every k x k component at once (a unique optimum is scipy's too)."""
    perms = _PERMUTATIONS[k]
    cell = (comp * k + r) * k + c  # each component's k x k matrix, flattened
    dense = np.zeros((n_comp, k * k))
    dense.ravel()[cell] = score.take(pairs)
    pair_at = np.full((n_comp, k * k), -1, dtype=np.int64)
    pair_at.ravel()[cell] = pairs
    perm_cells = np.arange(k) * k + perms  # (k!, k): the cells of each assignment
    totals = dense.take(perm_cells.ravel(), axis=1).reshape(n_comp, len(perms), k).sum(axis=2)
    best = perm_cells.take(np.argmax(totals, axis=1), axis=0)  # (n_comp, k)
    chosen = np.take_along_axis(pair_at, best, axis=1).ravel()
    matched[chosen.compress(chosen >= 0)] = True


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
