r"""A* on the 8-connected grid: basic (geometry only) and weighted by the terrain gradient (eq. 14).

Weighted A* step cost (paper eq. 14, alpha = 40)::

    g(n) = g(cur) + sqrt(dr^2 + dc^2) + alpha |H(n) - H(cur)|

with cells of passability 1.0 blocked. The paper's heuristic is the Manhattan distance, inadmissible with
diagonal steps of cost sqrt(2); ``heuristic="octile"`` gives the admissible alternative. The open set is a
binary heap with lazy deletion; the search runs compiled (numba).
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
from numba import njit

from vinepaper.planners.base import PlanningError, PlanResult, check_endpoint
from vinepaper.sim.terrain import RESOLUTION

HEURISTICS = ("manhattan", "octile", "euclidean", "zero")
_SQRT2 = math.sqrt(2.0)
_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)


@njit(cache=True, inline="always")
def _h(kind, weight, dr, dc):
    if kind == 0:
        return weight * (dr + dc)
    if kind == 1:
        return weight * (max(dr, dc) + (_SQRT2 - 1.0) * min(dr, dc))
    if kind == 2:
        return weight * math.sqrt(dr * dr + dc * dc)
    return 0.0


@njit(cache=True)
def _search(values, blocked, rows, cols, start, goal, alpha, kind, weight, dr_, dc_):
    n = rows * cols
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    gr, gc = goal // cols, goal % cols
    sr, sc = start // cols, start % cols
    g[start] = 0.0
    heap = [(_h(kind, weight, abs(sr - gr), abs(sc - gc)), 0.0, start)]
    expanded = 0
    while len(heap) > 0:
        _, g_cur, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = 1
        expanded += 1
        if cur == goal:
            break
        r, c = cur // cols, cur % cols
        h_cur = values[cur]
        for k in range(8):
            nr, nc = r + dr_[k], c + dc_[k]
            if nr < 0 or nc < 0 or nr >= rows or nc >= cols:
                continue
            nb = nr * cols + nc
            if closed[nb] or blocked[nb]:
                continue
            base = _SQRT2 if (dr_[k] != 0 and dc_[k] != 0) else 1.0
            ng = g_cur + base + alpha * abs(values[nb] - h_cur)
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                heapq.heappush(heap, (ng + _h(kind, weight, abs(nr - gr), abs(nc - gc)), ng, nb))
    return g[goal], parent, closed[goal] == 1, expanded


def _run(grid, start, goal, *, alpha, blocked, heuristic, heuristic_weight) -> PlanResult:
    t0 = time.perf_counter()
    if heuristic not in HEURISTICS:
        raise ValueError(f"unknown heuristic {heuristic!r}: use one of {', '.join(HEURISTICS)}")
    grid = np.asarray(getattr(grid, "grid", grid), dtype=np.float64)
    if grid.ndim != 2:
        raise PlanningError(f"grid must be 2-D, got shape {grid.shape}")
    rows, cols = grid.shape
    bval = 1.0 if blocked else None
    sr, sc = check_endpoint(grid, start, "start", blocked_value=bval)
    gr, gc = check_endpoint(grid, goal, "goal", blocked_value=bval)
    values = np.ascontiguousarray(grid).ravel()
    mask = (values >= 1.0) if blocked else np.zeros(values.size, dtype=bool)
    cost, parent, found, expanded = _search(values, mask, rows, cols, sr * cols + sc, gr * cols + gc,
                                            float(alpha), HEURISTICS.index(heuristic), float(heuristic_weight),
                                            _DR, _DC)
    if not found:
        raise PlanningError(f"no route from {(sr, sc)} to {(gr, gc)}: the goal is walled off by blocked cells")
    path = [gr * cols + gc]
    while path[-1] != sr * cols + sc:
        path.append(int(parent[path[-1]]))
    idx = np.array(path[::-1], dtype=np.int64)
    cells = np.stack([idx // cols, idx % cols], axis=1)
    return PlanResult(cells, float(cost), int(expanded), time.perf_counter() - t0, RESOLUTION,
                      info={"planner": "weighted_astar" if blocked else "astar", "heuristic": heuristic,
                            "alpha": alpha})


def weighted_astar(grid, start, goal, *, alpha: float = 40.0, heuristic: str = "manhattan",
                   heuristic_weight: float = 1.0) -> PlanResult:
    """Weighted A* (paper eq. 14): Euclidean step plus ``alpha |H(n) - H(cur)|``, cells equal to 1.0 blocked.

    :param grid: ``(rows, cols)`` passability in [0, 1].
    :param start: 0-based ``(row, col)`` start cell.
    :param goal: 0-based ``(row, col)`` goal cell.
    :param alpha: terrain-gradient weight (the paper's 40).
    :param heuristic: ``"manhattan"`` (the paper's, inadmissible), ``"octile"`` (admissible), ``"euclidean"``,
        or ``"zero"`` (Dijkstra).
    :return: a :class:`PlanResult`; ``n_expanded`` counts expanded nodes.
    :raises PlanningError: when start or goal is off the grid or blocked, or no route exists.
    """
    return _run(grid, start, goal, alpha=alpha, blocked=True, heuristic=heuristic,
                heuristic_weight=heuristic_weight)


def astar(grid, start, goal, *, heuristic: str = "manhattan", heuristic_weight: float = 1.0) -> PlanResult:
    """Basic A*: unit and diagonal step costs only, passability ignored (nothing is blocked)."""
    return _run(grid, start, goal, alpha=0.0, blocked=False, heuristic=heuristic,
                heuristic_weight=heuristic_weight)
