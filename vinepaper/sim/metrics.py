"""Route metrics shared by planners and learned agents (paper Sec. 4, "Test scenarios and metrics").

* path length: the sum of step displacements ``sum |p_{k+1} - p_k|`` [m];
* impassability at a step: the mean passability over the ``window x window`` cells centred on the robot's
  cell (off-map cells count as 1), in %; optionally the share of those cells at or above a ``threshold``
  instead (one of the authors' scripts counts cells >= 0.8);
* average and maximum impassability over the run.

All take plain arrays: a planner's cell path (``cells * res``) and a robot's executed trajectory are measured by
the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinepaper.sim.layout import COLLISION_CELLS, HITBOX, RESOLUTION
from vinepaper.sim.terrain import world_to_cell


def path_length(points) -> float:
    """Total length [m] of an ``(n, 2)`` polyline in metres."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2) in metres, got {points.shape}")
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def impassability_series(grid, points, *, window: int = HITBOX, threshold: float | None = None,
                         resolution: float = RESOLUTION) -> np.ndarray:
    """Impassability [%] at each point of an ``(n, 2)`` trajectory in metres.

    :param grid: ``(rows, cols)`` passability in [0, 1].
    :param window: odd side of the square window centred on the point's nearest cell.
    :param threshold: ``None`` for the mean passability (the paper's "mean obstacle density"); a value for
        the share of cells with passability ``>= threshold``.
    :return: ``(n,)`` values in [0, 100].
    """
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd number of cells, got {window}")
    grid = np.asarray(getattr(grid, "grid", grid), dtype=np.float64)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    row, col = world_to_cell(points[:, 0], points[:, 1], resolution)
    k = np.arange(window) - window // 2
    rr = row[:, None, None] + k[None, :, None]
    cc = col[:, None, None] + k[None, None, :]
    inside = (rr >= 0) & (cc >= 0) & (rr < grid.shape[0]) & (cc < grid.shape[1])
    vals = np.where(inside, grid[np.clip(rr, 0, grid.shape[0] - 1), np.clip(cc, 0, grid.shape[1] - 1)], 1.0)
    if threshold is not None:
        vals = (vals >= threshold).astype(np.float64)
    return 100.0 * vals.mean(axis=(1, 2))


def collision_series(grid, points, *, cells: int = COLLISION_CELLS, resolution: float = RESOLUTION) -> np.ndarray:
    """Whether each point is in collision: at least ``cells`` of its 5 x 5 hitbox cells at 1.0 (the MDP's rule)."""
    share = impassability_series(grid, points, window=5, threshold=1.0, resolution=resolution)
    return np.rint(share * 25 / 100).astype(np.int64) >= cells


@dataclass(frozen=True)
class RouteMetrics:
    """The paper's three metrics plus the step count and the steps in collision."""

    path_length_m: float
    avg_impassability_pct: float
    max_impassability_pct: float
    n_steps: int
    collision_steps: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def route_metrics(grid, points, *, window: int = HITBOX, threshold: float | None = None,
                  resolution: float = RESOLUTION) -> RouteMetrics:
    """Path length, average and maximum impassability, step count and collision steps of an ``(n, 2)``
    trajectory in metres."""
    series = impassability_series(grid, points, window=window, threshold=threshold, resolution=resolution)
    hits = int(collision_series(grid, points, resolution=resolution).sum())
    return RouteMetrics(path_length(points), float(series.mean()), float(series.max()), len(points) - 1, hits)
