r"""A* on the 8-connected grid: basic (geometry only) and weighted by the terrain gradient (eq. 14).

Weighted A* step cost (paper eq. 14, alpha = 40)::

    g(n) = g(cur) + sqrt(dr^2 + dc^2) + alpha |H(n) - H(cur)|

with cells of passability 1.0 blocked. The paper's heuristic is the Manhattan distance, inadmissible with
diagonal steps of cost sqrt(2); ``heuristic="octile"`` gives the admissible alternative. The open set is a
binary heap (``heapq``) with lazy deletion.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np

from ..terrain import RESOLUTION
from .base import PlanningError, PlanResult, check_endpoint

_SQRT2 = math.sqrt(2.0)
_MOVES = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
HEURISTICS = ("manhattan", "octile", "euclidean", "zero")


def _heuristic(name: str, weight: float):
    if name == "manhattan":
        return lambda dr, dc: weight * (dr + dc)
    if name == "octile":
        return lambda dr, dc: weight * (max(dr, dc) + (_SQRT2 - 1.0) * min(dr, dc))
    if name == "euclidean":
        return lambda dr, dc: weight * math.hypot(dr, dc)
    if name == "zero":
        return lambda dr, dc: 0.0
    raise ValueError(f"unknown heuristic {name!r}: use one of {', '.join(HEURISTICS)}")


def _search(grid, start, goal, *, alpha, blocked, heuristic, heuristic_weight) -> PlanResult:
    t0 = time.perf_counter()
    grid = np.asarray(grid, dtype=np.float64)
    if grid.ndim != 2:
        raise PlanningError(f"grid must be 2-D, got shape {grid.shape}")
    rows, cols = grid.shape
    bval = 1.0 if blocked else None
    sr, sc = check_endpoint(grid, start, "start", blocked_value=bval)
    gr, gc = check_endpoint(grid, goal, "goal", blocked_value=bval)
    h = _heuristic(heuristic, heuristic_weight)

    values = grid.ravel().tolist()
    is_blocked = (grid.ravel() >= 1.0).tolist() if blocked else [False] * (rows * cols)
    n = rows * cols
    g_cost = [math.inf] * n
    parent = [-1] * n
    closed = bytearray(n)
    s, goal_i = sr * cols + sc, gr * cols + gc
    g_cost[s] = 0.0
    heap = [(h(abs(sr - gr), abs(sc - gc)), 0.0, s)]
    moves = [(dr, dc, math.hypot(dr, dc)) for dr, dc in _MOVES]
    expanded = 0
    while heap:
        _, g_cur, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = 1
        expanded += 1
        if cur == goal_i:
            break
        r, c = divmod(cur, cols)
        h_cur = values[cur]
        for dr, dc, base in moves:
            nr, nc = r + dr, c + dc
            if nr < 0 or nc < 0 or nr >= rows or nc >= cols:
                continue
            nb = nr * cols + nc
            if closed[nb] or is_blocked[nb]:
                continue
            ng = g_cur + base + alpha * abs(values[nb] - h_cur)
            if ng < g_cost[nb]:
                g_cost[nb] = ng
                parent[nb] = cur
                heapq.heappush(heap, (ng + h(abs(nr - gr), abs(nc - gc)), ng, nb))
    if not closed[goal_i]:
        raise PlanningError(f"no route from {(sr, sc)} to {(gr, gc)}: the goal is walled off by blocked cells")
    path = [goal_i]
    while path[-1] != s:
        path.append(parent[path[-1]])
    cells = np.array([divmod(i, cols) for i in reversed(path)], dtype=np.int64)
    return PlanResult(cells, float(g_cost[goal_i]), expanded, time.perf_counter() - t0, RESOLUTION,
                      info={"heuristic": heuristic, "alpha": alpha})


def weighted_astar(grid, start, goal, *, alpha: float = 40.0, heuristic: str = "manhattan",
                   heuristic_weight: float = 1.0) -> PlanResult:
    """Weighted A* (paper eq. 14): Euclidean step plus ``alpha |H(n) - H(cur)|``, cells equal to 1.0 blocked.

    :param grid: ``(rows, cols)`` passability in [0, 1].
    :param start: 0-based ``(row, col)`` start cell.
    :param goal: 0-based ``(row, col)`` goal cell.
    :param alpha: terrain-gradient weight (the paper's 40).
    :param heuristic: ``"manhattan"`` (the paper's, inadmissible), ``"octile"`` (admissible), ``"euclidean"``,
        or ``"zero"`` (Dijkstra).
    :raises PlanningError: when start or goal is off the grid or blocked, or no route exists.
    """
    return _search(grid, start, goal, alpha=alpha, blocked=True, heuristic=heuristic,
                   heuristic_weight=heuristic_weight)


def astar(grid, start, goal, *, heuristic: str = "manhattan", heuristic_weight: float = 1.0) -> PlanResult:
    """Basic A*: unit and diagonal step costs only, passability ignored (nothing is blocked)."""
    return _search(grid, start, goal, alpha=0.0, blocked=False, heuristic=heuristic,
                   heuristic_weight=heuristic_weight)
