"""The one result type every planner returns, and the route helper that chains a planner over waypoints."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from vinepaper.sim.terrain import RESOLUTION


class PlanningError(ValueError):
    """A query the planner cannot answer: start or goal blocked or off the grid, or no route."""


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns.

    :param cells: ``(n, 2)`` path as 0-based (row, col) cells, start and goal included (float for
        trajectory optimisers, whose points are continuous).
    :param cost: the planner's own objective for the path.
    :param n_expanded: nodes expanded (graph search) or cost evaluations (trajectory optimisers).
    :param runtime_s: [s] wall time of the query.
    :param resolution: [m] cell size, for :attr:`points`.
    """

    cells: np.ndarray
    cost: float
    n_expanded: int
    runtime_s: float
    resolution: float = RESOLUTION
    info: dict = field(default_factory=dict)

    @property
    def points(self) -> np.ndarray:
        """``(n, 2)`` path in metres, ``x = row * res``, ``y = col * res``."""
        return np.asarray(self.cells, dtype=np.float64) * self.resolution


def check_endpoint(grid: np.ndarray, cell, name: str, *, blocked_value: float | None = 1.0) -> tuple[int, int]:
    """Validate a (row, col) cell for a planner query; return it as ints."""
    r, c = (int(round(v)) for v in cell)
    if not (0 <= r < grid.shape[0] and 0 <= c < grid.shape[1]):
        raise PlanningError(f"{name} cell {(r, c)} lies outside the {grid.shape[0]} x {grid.shape[1]} grid")
    if blocked_value is not None and grid[r, c] >= blocked_value:
        raise PlanningError(
            f"{name} cell {(r, c)} is blocked (passability {grid[r, c]:.2f} >= {blocked_value}); "
            "move it onto passable ground"
        )
    return r, c


def plan_route(planner: Callable[..., PlanResult], grid: np.ndarray, waypoints: Sequence, **kwargs) -> PlanResult:
    """Chain ``planner(grid, a, b, **kwargs)`` over consecutive waypoints into one :class:`PlanResult`.

    The joined path lists each shared waypoint once; cost, expansions and runtime are summed.
    """
    waypoints = [tuple(w) for w in waypoints]
    if len(waypoints) < 2:
        raise PlanningError("a route needs at least two waypoints")
    parts = [planner(grid, a, b, **kwargs) for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)]
    cells = np.concatenate([parts[0].cells] + [p.cells[1:] for p in parts[1:]])
    return PlanResult(
        cells=cells,
        cost=float(sum(p.cost for p in parts)),
        n_expanded=int(sum(p.n_expanded for p in parts)),
        runtime_s=float(sum(p.runtime_s for p in parts)),
        resolution=parts[0].resolution,
        info={"legs": parts},
    )
