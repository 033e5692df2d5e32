"""Where the people are: a procedural crowd, or real trajectories laid on the ground.

Both give a :class:`Crowd`: ground positions in local ENU metres for every frame and person slot,
with presence and identity. The procedural crowd is stepped frame by frame, vectorised over
people (no loop per person): walkers in a few main flows (two or more flows cross), groups that
share a leader's heading and speed, stop-and-go, standing people and dense standing clusters. A
walker that leaves the crowd's area comes back in at the opposite edge as a new person (a new
id), so the density stays put and people enter and leave the view.

Real trajectories (DroneCrowd's come from a hovering drone, so their image paths are ground
paths) are scaled from pixels to metres with the ground width their emulated altitude gives and
centred on the origin; a person is present where the annotation has a row.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crowdtrack.errors import ConfigError, require
from crowdtrack.types import MotTable

#: People a simulated crowd may have at once (the dense preset has 2,500).
MAX_PEOPLE = 100_000


@dataclass(frozen=True, slots=True)
class CrowdConfig:
    """The procedural crowd.

    Attributes:
        people: number of person slots (people in the area at any time).
        area_m: (width, height) of the crowd's area around the origin, m; 0 = fit the camera's view.
        speed_mps: range of walking speeds (uniform).
        standing_fraction: share of people who stand (a few in dense clusters).
        clusters: number of dense standing clusters.
        cluster_radius_m: spread of a cluster (Gaussian sigma).
        group_fraction: share of walkers who walk in groups ...
        group_size: ... of this many (min, max), side by side behind a leader.
        flows: main walking directions, evenly spread (2: people cross each other).
        heading_spread_deg: spread of a walker's heading around its flow.
        turn_deg_per_s: random drift of a walker's heading.
        stop_rate_per_s: chance per second that a walker stops ...
        stop_s: ... for a duration in this range (min, max).
    """

    people: int = 200
    area_m: tuple[float, float] = (0.0, 0.0)
    speed_mps: tuple[float, float] = (0.8, 1.8)
    standing_fraction: float = 0.25
    clusters: int = 2
    cluster_radius_m: float = 3.0
    group_fraction: float = 0.4
    group_size: tuple[int, int] = (2, 4)
    flows: int = 2
    heading_spread_deg: float = 20.0
    turn_deg_per_s: float = 10.0
    stop_rate_per_s: float = 0.03
    stop_s: tuple[float, float] = (2.0, 8.0)

    def __post_init__(self) -> None:
        require(self, ("people",), lambda v: 0 <= v <= MAX_PEOPLE, f"from 0 to {MAX_PEOPLE:,}")
        require(self, ("clusters", "flows"), lambda v: 0 <= v <= 1000, "from 0 to 1,000")
        require(self, ("standing_fraction", "group_fraction"), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        require(self, ("cluster_radius_m", "heading_spread_deg", "turn_deg_per_s", "stop_rate_per_s"),
                lambda v: v >= 0, ">= 0")
        require(self, ("speed_mps", "stop_s"), lambda v: len(v) == 2 and 0 <= v[0] <= v[1] <= 1e4,
                "a (min, max) pair with 0 <= min <= max <= 10,000")
        require(self, ("group_size",), lambda v: len(v) == 2 and 0 <= v[0] <= v[1] <= 100,
                "a (min, max) pair with 0 <= min <= max <= 100")
        require(self, ("area_m",), lambda v: len(v) == 2 and 0 <= min(v) and max(v) <= 1e5,
                "a (width, height) pair in [0, 100,000] m")


@dataclass(frozen=True, slots=True, eq=False)
class Crowd:
    """People on the ground over a clip.

    Attributes:
        xy: (F, N, 2) east/north of each person slot in each frame, m.
        heading: (F, N) direction each person faces, radians clockwise from north.
        present: (F, N) bool, the person is in the scene (real trajectories have gaps).
        ids: (F, N) int64 identity of the person in each slot (a slot's id changes when its walker
            leaves and a new one enters), 1-based.
        moving: (F, N) bool, walking in this frame (for the gait sway).
    """

    xy: np.ndarray
    heading: np.ndarray
    present: np.ndarray
    ids: np.ndarray
    moving: np.ndarray

    @property
    def num_frames(self) -> int:
        """Frames in the clip."""
        return self.xy.shape[0]

    @property
    def num_ids(self) -> int:
        """Distinct people over the clip."""
        return int(self.ids.max()) if self.ids.size else 0


def procedural_crowd(config: CrowdConfig, frames: int, fps: float, area_m: tuple[float, float],
                     rng: np.random.Generator, centre: tuple[float, float] = (0.0, 0.0),
                     walkable: Callable[[np.ndarray], np.ndarray] | None = None) -> Crowd:
    """A crowd of ``config.people`` in an ``area_m`` (width, height) rectangle around ``centre``.

    ``walkable(xy) -> bool`` keeps people off water and roofs: nobody starts there, and a walker
    about to step there stays and turns away.
    """
    width, height = config.area_m if min(config.area_m) > 0 else area_m
    n = config.people
    dt = 1.0 / fps
    half = np.array([width / 2.0, height / 2.0])
    mid = np.asarray(centre, dtype=float)
    standing = rng.random(n) < config.standing_fraction
    pos = rng.uniform(-half, half, (n, 2))
    if config.clusters and standing.any():  # half the standing people gather in dense clusters
        centre = rng.uniform(-half * 0.7, half * 0.7, (config.clusters, 2))
        clustered = standing & (rng.random(n) < 0.5)
        member = rng.integers(0, config.clusters, n)
        pos = np.where(clustered[:, None], centre[member] + rng.normal(0, config.cluster_radius_m, (n, 2)), pos)
    if walkable is not None:
        for _ in range(20):  # resample who starts on water or a roof (a loop of a few rounds, not over people)
            bad = ~walkable(pos + mid)
            if not bad.any():
                break
            pos[bad] = rng.uniform(-half, half, (int(bad.sum()), 2))
    flow = rng.integers(0, max(config.flows, 1), n)
    flow_heading = rng.uniform(0, 2 * math.pi) + 2 * math.pi * flow / max(config.flows, 1)
    heading = flow_heading + np.radians(rng.normal(0, config.heading_spread_deg, n))
    speed = rng.uniform(*config.speed_mps, n)
    leader = _groups(config, standing, rng)
    offset = _rotate(_group_offsets(leader, rng), heading[np.maximum(leader, 0)])  # formation fixed on the ground
    stop_left = np.zeros(n)
    ids = np.arange(1, n + 1)
    next_id = n + 1
    xy = np.empty((frames, n, 2))
    head = np.empty((frames, n))
    out_ids = np.empty((frames, n), np.int64)
    moving_out = np.empty((frames, n), dtype=bool)
    for f in range(frames):
        walking = ~standing & (stop_left <= 0)
        stop_left -= dt
        stops = walking & (rng.random(n) < config.stop_rate_per_s * dt)
        stop_left[stops] = rng.uniform(*config.stop_s, int(stops.sum()))
        heading = heading + np.radians(rng.normal(0, config.turn_deg_per_s * math.sqrt(dt), n))
        heading = np.where(leader >= 0, heading[np.maximum(leader, 0)], heading)  # groups follow the leader
        step = (walking * speed * dt)[:, None] * np.stack([np.sin(heading), np.cos(heading)], 1)
        if walkable is not None:  # a walker about to step off walkable ground turns away instead
            blocked = walking & ~walkable(pos + step + mid)
            if blocked.any():
                step[blocked] = 0.0
                heading[blocked] += rng.uniform(0.5 * math.pi, 1.5 * math.pi, int(blocked.sum()))
        pos = pos + step
        grouped = leader >= 0
        pos[grouped] = pos[leader[grouped]] + offset[grouped]
        pos = pos + np.where(standing[:, None], rng.normal(0, 0.01, (n, 2)), 0.0)  # standing people sway
        outside = (np.abs(pos) > half).any(axis=1) & ~grouped
        if outside.any():  # leaves at one edge, a new person (or group) enters at the opposite one
            pos[outside] = np.clip(-pos[outside], -half, half) * 0.999
            renewed = outside | (grouped & outside[np.maximum(leader, 0)])
            ids[renewed] = next_id + np.arange(int(renewed.sum()))
            next_id += int(renewed.sum())
            pos[grouped] = pos[leader[grouped]] + offset[grouped]
        xy[f], head[f], out_ids[f], moving_out[f] = pos + mid, heading, ids, walking
    return Crowd(xy, head, np.ones((frames, n), dtype=bool), out_ids, moving_out)


def _groups(config: CrowdConfig, standing: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N,) index of each walker's group leader, -1 for leaders and loners."""
    n = len(standing)
    leader = np.full(n, -1)
    walkers = np.flatnonzero(~standing & (rng.random(n) < config.group_fraction))
    lo, hi = config.group_size
    start = 0
    while start < len(walkers):  # a loop over groups at set-up, not over people per frame
        size = int(rng.integers(max(lo, 1), max(hi, 1) + 1))
        members = walkers[start:start + size]
        leader[members[1:]] = members[0]
        start += size
    return leader


def _group_offsets(leader: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 2) place of each follower relative to its leader (right, forward), m: side by side, 0.6 m apart."""
    offset = np.zeros((len(leader), 2))
    followers = np.flatnonzero(leader >= 0)
    rank = np.zeros(len(leader))
    for i, f in enumerate(followers):  # set-up only
        rank[f] = 1 + np.count_nonzero(leader[followers[:i]] == leader[f])
    side = np.where(rank % 2 == 1, 1.0, -1.0) * np.ceil(rank / 2)
    offset[:, 0] = side * 0.6 + rng.normal(0, 0.05, len(leader))
    offset[:, 1] = rng.normal(0, 0.3, len(leader)) * (leader >= 0)
    return offset * (leader >= 0)[:, None]


def _rotate(right_forward: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(right, forward) offsets of people facing ``heading`` as (east, north)."""
    s, c = np.sin(heading), np.cos(heading)
    r, fwd = right_forward[:, 0], right_forward[:, 1]
    return np.stack([r * c + fwd * s, -r * s + fwd * c], 1)


def trajectory_crowd(gt: MotTable, frames: int, metres_per_px: float, image_size: tuple[int, int]) -> Crowd:
    """Real trajectories as a crowd: pixels scaled to metres, image centre at the origin (north up)."""
    if len(gt.frame) == 0:
        raise ConfigError("crowd", "the trajectory file has no rows")
    people, slot = np.unique(gt.id, return_inverse=True)
    n = len(people)
    xy = np.zeros((frames, n, 2))
    present = np.zeros((frames, n), dtype=bool)
    inside = (gt.frame >= 1) & (gt.frame <= frames)
    f, s = gt.frame[inside] - 1, slot[inside]
    east = (gt.xy[inside, 0] - image_size[0] / 2.0) * metres_per_px
    north = (image_size[1] / 2.0 - gt.xy[inside, 1]) * metres_per_px
    xy[f, s] = np.stack([east, north], 1)
    present[f, s] = True
    step = np.diff(xy, axis=0, prepend=xy[:1])
    heading = np.arctan2(step[..., 0], step[..., 1])
    moving = np.hypot(step[..., 0], step[..., 1]) > 0.01
    return Crowd(xy, heading, present, np.broadcast_to(people[None, :], (frames, n)).astype(np.int64), moving)
