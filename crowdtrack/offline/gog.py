"""GOG: the globally-optimal greedy min-cost-flow tracker (Pirsiavash, Ramanan, Fowlkes, CVPR 2011), for points.

The offline baseline of DroneCrowd's toolkit and of the paper. Every detection is a node with a
cost from its confidence, ``-log(p / (1 - p))`` (negative for a confident detection); a link
joins detections of frames ``t`` and ``t + g`` (``1 <= g <= max_gap``) closer than
``link_px * g`` and costs ``link_weight * d / (link_px * g) + gap_cost * (g - 1)``; a track pays
``entry_cost`` to start and ``exit_cost`` to end. Tracks are found greedily, one at a time: the
cheapest source-to-sink path of the remaining detections (a dynamic programme over frames, the
graph being acyclic) becomes a track and its detections leave the graph, until no path costs
less than zero. This is the paper's greedy variant, without the residual re-routing of exact
min-cost flow. After a track is taken, only the nodes whose cheapest path ran through it (and
their descendants) are recomputed.

Tracks are returned with their gaps filled by linear interpolation (an offline method may).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdtrack._arrays import concat_ranges
from crowdtrack.errors import require
from crowdtrack.types import MotTable


@dataclass(frozen=True, slots=True)
class GOGConfig:
    """Costs of the flow graph (see the module docstring); distances in px, gaps in frames.

    The defaults were chosen on simulated detections (``crowdtrack detsim``, DroneCrowd preset) of
    three DroneCrowd sequences (034, 070, 103): long gaps bridge the bursts of missed detections.
    """

    link_px: float = 5.0
    link_weight: float = 2.0
    max_gap: int = 15
    gap_cost: float = 0.2
    entry_cost: float = 6.0
    exit_cost: float = 6.0
    min_length: int = 10

    def __post_init__(self) -> None:
        require(self, ("link_px",), lambda v: v > 0, "> 0")
        require(self, ("max_gap",), lambda v: v >= 1, ">= 1")
        require(self, ("link_weight", "gap_cost", "entry_cost", "exit_cost"), lambda v: v >= 0, ">= 0")


def _links(frame: np.ndarray, xy: np.ndarray, config: GOGConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(source, target, cost) of every admissible link, sorted by target."""
    bounds = np.searchsorted(frame, np.arange(frame.min(), frame.max() + config.max_gap + 2))
    f0 = int(frame.min())
    src, dst, cost = [], [], []
    trees: dict[int, cKDTree | None] = {}

    def tree(f: int) -> cKDTree | None:
        if f not in trees:
            lo, hi = bounds[f - f0], bounds[f - f0 + 1]
            trees[f] = cKDTree(xy[lo:hi]) if hi > lo else None
        return trees[f]

    for f in range(f0, int(frame.max())):
        a = tree(f)
        if a is None:
            continue
        a0 = bounds[f - f0]
        for g in range(1, config.max_gap + 1):
            if f + g - f0 + 1 >= len(bounds):
                break
            b = tree(f + g)
            if b is None:
                continue
            radius = config.link_px * g
            found = a.sparse_distance_matrix(b, radius, output_type="ndarray")
            if len(found) == 0:
                continue
            src.append(a0 + found["i"].astype(np.int64))
            dst.append(bounds[f + g - f0] + found["j"].astype(np.int64))
            cost.append(config.link_weight * found["v"] / radius + config.gap_cost * (g - 1))
        trees.pop(f, None)
    if not src:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    s, d, c = np.concatenate(src), np.concatenate(dst), np.concatenate(cost)
    order = np.argsort(d, kind="stable")
    return s[order], d[order], c[order]


def gog_tracks(det: MotTable, config: GOGConfig = GOGConfig()) -> MotTable:
    """Tracks of one sequence's detections (frame-sorted), as a MOT table with gaps interpolated.

    >>> det = MotTable.from_points(np.arange(1, 21), np.zeros(20, int), np.c_[np.arange(20.0), np.zeros(20)],
    ...                            np.full(20, 0.9))
    >>> t = gog_tracks(det)
    >>> len(t), sorted(set(t.id.tolist()))
    (20, [1])
    """
    n = len(det)
    if n == 0:
        return MotTable.empty()
    frame, xy = det.frame, det.xy
    p = np.clip(det.conf, 1e-6, 1 - 1e-6)
    node_cost = -np.log(p / (1 - p))
    src, dst, link_cost = _links(frame, xy, config)
    in_start = np.searchsorted(dst, np.arange(n + 1))  # incoming links of node i: in_start[i]:in_start[i+1]
    alive = np.ones(n, dtype=bool)
    best = np.empty(n)
    back = np.full(n, -1)
    bounds = np.searchsorted(frame, np.arange(frame.min(), frame.max() + 2))
    graph = _Graph(in_start, src, link_cost, node_cost, config.entry_cost)
    for k in range(len(bounds) - 1):  # the first programme: every node, frame after frame
        graph.relax(np.arange(bounds[k], bounds[k + 1]), alive, best, back)
    changed = np.zeros(n + 1, dtype=bool)  # index -1 (no predecessor) stays False
    tracks: list[np.ndarray] = []
    while True:
        total = np.where(alive, best + config.exit_cost, np.inf)
        end = int(np.argmin(total))
        if not total[end] < 0:
            break
        path = [end]
        while back[path[-1]] >= 0:
            path.append(int(back[path[-1]]))
        rows = np.array(path[::-1])
        alive[rows] = False
        tracks.append(rows)
        _repair(graph, bounds, rows, alive, best, back, changed)
    return _interpolated(det, [t for t in tracks if frame[t[-1]] - frame[t[0]] + 1 >= config.min_length])


@dataclass(frozen=True, slots=True)
class _Graph:
    in_start: np.ndarray  # incoming links of node i: in_start[i]:in_start[i + 1]
    src: np.ndarray
    link_cost: np.ndarray
    node_cost: np.ndarray
    entry: float

    def relax(self, rows: np.ndarray, alive: np.ndarray, best: np.ndarray, back: np.ndarray) -> np.ndarray:
        """Recompute the cheapest path into ``rows`` (one frame) from their live predecessors.

        Returns the rows whose cost or predecessor changed.
        """
        old_best, old_back = best[rows].copy(), back[rows].copy()
        best[rows] = self.entry + self.node_cost[rows]
        back[rows] = -1
        counts = self.in_start[rows + 1] - self.in_start[rows]
        edges = concat_ranges(self.in_start[rows], self.in_start[rows + 1])
        if len(edges):
            s = self.src.take(edges)
            ok = alive.take(s)
            target = np.repeat(rows, counts).compress(ok)
            edges, s = edges.compress(ok), s.compress(ok)
            via = best.take(s) + self.link_cost.take(edges)
            order = np.lexsort((via, target))
            t_sorted = target.take(order)
            first = np.ones(len(order), dtype=bool)
            first[1:] = t_sorted[1:] != t_sorted[:-1]
            t_best, e_best = t_sorted[first], order[first]
            cand = via[e_best] + self.node_cost[t_best]
            better = cand < best[t_best]
            best[t_best[better]] = cand[better]
            back[t_best[better]] = s[e_best[better]]
        return rows[(best[rows] != old_best) | (back[rows] != old_back)]


def _repair(graph: _Graph, bounds: np.ndarray, removed: np.ndarray, alive: np.ndarray, best: np.ndarray,
            back: np.ndarray, changed: np.ndarray) -> None:
    """Update the programme after ``removed`` left the graph.

    Costs only grow when nodes leave, so a node whose best predecessor neither left nor changed
    keeps its best path: only the descendants of changed nodes are recomputed, frame by frame.
    """
    changed[removed] = True
    touched = [removed]
    first = int(np.searchsorted(bounds, removed[0], side="right")) - 1
    for k in range(first, len(bounds) - 1):
        lo, hi = bounds[k], bounds[k + 1]
        if hi == lo:
            continue
        rows = lo + np.flatnonzero(changed.take(back[lo:hi]) & alive[lo:hi])
        if len(rows):
            moved = graph.relax(rows, alive, best, back)
            changed[moved] = True
            touched.append(moved)
    changed[np.concatenate(touched)] = False


def _interpolated(det: MotTable, tracks: list[np.ndarray]) -> MotTable:
    """The tracks' rows, with missing frames inside a track filled linearly."""
    frames, ids, xys, confs = [], [], [], []
    for track_id, rows in enumerate(tracks, start=1):
        f = det.frame[rows]
        full = np.arange(f[0], f[-1] + 1)
        xy = det.xy[rows]
        frames.append(full)
        ids.append(np.full(len(full), track_id))
        xys.append(np.column_stack([np.interp(full, f, xy[:, 0]), np.interp(full, f, xy[:, 1])]))
        confs.append(np.full(len(full), float(det.conf[rows].mean())))
    if not frames:
        return MotTable.empty()
    frame = np.concatenate(frames)
    order = np.lexsort((np.concatenate(ids), frame))
    return MotTable.from_points(frame[order], np.concatenate(ids)[order], np.concatenate(xys)[order],
                                np.concatenate(confs)[order])
