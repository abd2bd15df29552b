"""Tasks: the segments and routes training episodes are drawn from — the paper's five training routes, seeded
synthetic vineyards, or the ``general`` profile's pool of routes across the aerial map's training region and
synthetic vineyards (:func:`training_pool`) — and the routes a ``general`` run's periodic evaluation drives."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vinepaper.sim.aerial import MAP_CHOICES, load_aerial_map, resolve_map
from vinepaper.sim.benchmark import _check_full_map, place_waypoints, synthetic_map, synthetic_parameters
from vinepaper.sim.layout import RESOLUTION
from vinepaper.sim.scenarios import Segment
from vinepaper.sim.split import DEFAULT_SPLIT, Split, box_corners, crops_within
from vinepaper.sim.terrain import MapStack, PassabilityMap, surveyed_mask


@dataclass(frozen=True, eq=False)
class Task:
    """Segments and their routes; resets choose a segment uniformly, then one of its routes uniformly,
    swap start and goal with probability 0.5 and draw the heading uniformly in [-pi, pi) (docs/model.md#reset).

    :param name: e.g. ``"paper-training"`` or ``"synthetic(seed=0)"``.
    :param segments: :class:`vinepaper.sim.scenarios.Segment` objects.
    """

    name: str
    segments: tuple

    def __post_init__(self) -> None:
        if not self.segments or any(len(s.routes) == 0 for s in self.segments):
            raise ValueError(f"task {self.name!r}: every segment needs at least one route")
        object.__setattr__(self, "maps", MapStack([s.map for s in self.segments]))

    def sample(self, rng: np.random.Generator, resolution: float = RESOLUTION):
        """One reset draw from ``rng``: ``(map_id, start_xy, goal_xy, theta)``.

        One call ``rng.random(4)`` gives the segment, the route, the swap and the heading, so a reset costs
        one generator call (resets of many robots stay cheap).
        """
        u = rng.random(4)
        k = min(int(u[0] * len(self.segments)), len(self.segments) - 1)
        routes = self.segments[k].routes
        a, b = routes[min(int(u[1] * len(routes)), len(routes) - 1)]
        if u[2] < 0.5:
            a, b = b, a
        theta = -math.pi + 2.0 * math.pi * float(u[3])
        return k, a * resolution, b * resolution, theta


TASK_KINDS = ("paper", "general")


def make_task(map_source: str | PassabilityMap | Task = "auto", *, seed: int = 0, kind: str = "paper") -> Task:
    """The task episodes are drawn from.

    :param map_source: ``"aerial"`` (the paper's five training routes on segments A and B of the aerial map; fails
        if the map is not available), ``"synthetic"`` (two seeded synthetic vineyard segments), ``"auto"``
        (aerial if a local copy exists, else synthetic with a warning), an aerial :class:`PassabilityMap`, or a
        ready :class:`Task`.
    :param seed: seed of the synthetic segments (and of the general pool).
    :param kind: ``"paper"`` (the paper's routes, above) or ``"general"`` (the ``general`` profile's pool:
        routes drawn across the training region of the aerial map and over synthetic vineyards,
        :func:`training_pool`; synthetic vineyards only where the aerial map is not used).
    """
    from vinepaper.sim.scenarios import synthetic_segments, training_segments

    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"task_seed must be a whole number >= 0, got {seed!r}")
    if kind not in TASK_KINDS:
        raise ValueError(f"unknown task kind {kind!r}: use one of {', '.join(TASK_KINDS)}")
    if isinstance(map_source, Task):
        return map_source
    if kind == "general":
        if isinstance(map_source, PassabilityMap):
            aerial = map_source
        elif isinstance(map_source, str) and map_source in MAP_CHOICES:
            aerial = load_aerial_map() if resolve_map(map_source) == "aerial" else None
        else:
            raise ValueError(f"unknown map {map_source!r}: use one of {', '.join(MAP_CHOICES)} or a PassabilityMap")
        where = "aerial" if aerial is not None else "synthetic"
        return Task(f"general({where}, seed={seed})", tuple(training_pool(aerial, seed=seed)))
    if isinstance(map_source, PassabilityMap):
        return Task(f"paper-training({map_source.source})", tuple(training_segments(map_source)))
    if not isinstance(map_source, str) or map_source not in MAP_CHOICES:
        raise ValueError(f"unknown map {map_source!r}: use one of {', '.join(MAP_CHOICES)}, a PassabilityMap or a "
                         "Task")
    if resolve_map(map_source) == "aerial":
        return Task("paper-training(aerial)", tuple(training_segments(load_aerial_map())))
    return Task(f"synthetic(seed={seed})", tuple(synthetic_segments(seed)))


def training_pool(aerial: PassabilityMap | None, *, seed: int = 0, n_aerial: int = 40, n_synthetic: int = 24,
                  routes_per_map: int = 12, split: Split = DEFAULT_SPLIT) -> list[Segment]:
    """The ``general`` profile's training segments: 121 x 121 crops of the aerial map's training region and
    synthetic vineyards from the same generator family, each with ``routes_per_map`` start/goal pairs drawn by
    the benchmark's waypoint rule (free, 3-10 m, connected by weighted A*).

    No crop shares a cell with the held-out region (a test checks the masks); the synthetic maps use seeds
    drawn from another stream than the benchmark's.
    """
    rng = np.random.default_rng(7_000_001 + seed)
    out: list[Segment] = []
    size = 121
    if aerial is not None:
        _check_full_map(aerial)
        cands = crops_within(split.training(aerial.shape) & surveyed_mask(aerial.grid), size)
        for i in rng.permutation(len(cands)):
            if sum(s.corners is not None for s in out) == n_aerial:
                break
            r0, c0 = cands[i]
            corners = box_corners(r0, c0, size)
            seg_map = aerial.segment(corners, name=f"train-{r0}-{c0}")
            routes = _routes(seg_map.grid, rng, routes_per_map)
            if routes is not None:
                out.append(Segment(f"train-{r0}-{c0}", seg_map, np.asarray(corners), routes))
    for k in range(n_synthetic):
        for _ in range(20):
            entry = {"shape": [size, size], "map_seed": int(rng.integers(2**31)),
                     "generator": synthetic_parameters(rng)}
            seg_map = synthetic_map(entry)
            routes = _routes(seg_map.grid, rng, routes_per_map)
            if routes is not None:
                out.append(Segment(f"synthetic-train-{k:02d}", seg_map, None, routes))
                break
    return out


def _routes(grid, rng, n: int, tries: int = 40):
    """``(n, 2, 2)`` start/goal cells: one-leg chains of :func:`place_waypoints` (any direction)."""
    routes = []
    for _ in range(tries * n):
        placed = place_waypoints(grid, rng, n_legs=1, row_angle_deg=None, tries=3)
        if placed is not None:
            routes.append(placed[0])
            if len(routes) == n:
                return np.asarray(routes, dtype=np.int64)
    return None


def general_eval_task(task, n_segments: int = 20):
    """The periodic evaluation of a ``general`` run: the first route of ``n_segments`` of its pool's segments,
    spread evenly over the pool (half aerial crops, half synthetic vineyards in the default pool), so an
    evaluation costs about what the paper profile's does rather than the whole pool's 768 routes."""
    segs = task.segments
    pick = np.unique(np.linspace(0, len(segs) - 1, min(n_segments, len(segs))).round().astype(int))
    return Task(f"{task.name}[eval {len(pick)} routes]", tuple(replace(segs[i], routes=segs[i].routes[:1])
                                                              for i in pick))
