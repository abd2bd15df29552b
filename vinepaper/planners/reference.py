"""Plain references for the planners, written the way the authors' MATLAB does them: weighted A* whose open
set is a full array scan, and CHOMP and STOMP as Python loops over points and rollouts.

They are not used by the planners. They are the speed baselines of ``benchmarks/bench_planners.py`` and
independent cross-checks (``tests/test_reference.py``).
"""

from __future__ import annotations

import math


def astar_array_scan(grid, start, goal, *, alpha: float = 40.0, max_expansions: int | None = None):
    """Weighted A* (eq. 14) whose open set is a full array scan, as the authors' MATLAB does: every expansion
    takes the minimum of an f-array over all cells. Returns ``(cost, expansions)``; with ``max_expansions`` it
    stops early (``cost`` is then None) so that whole-map timings can be extrapolated per expansion."""
    import numpy as np

    grid = np.asarray(grid, dtype=np.float64)
    rows, cols = grid.shape
    g = np.full(grid.shape, np.inf)
    f = np.full(grid.shape, np.inf)
    closed = np.zeros(grid.shape, bool)
    g[start] = 0.0
    f[start] = abs(start[0] - goal[0]) + abs(start[1] - goal[1])
    expansions = 0
    while True:
        k = int(np.argmin(f))
        if not np.isfinite(f.flat[k]):
            return None, expansions
        r, c = divmod(k, cols)
        if (r, c) == tuple(goal):
            return float(g[r, c]), expansions
        f[r, c] = np.inf
        closed[r, c] = True
        expansions += 1
        if max_expansions is not None and expansions >= max_expansions:
            return None, expansions
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr or dc) and 0 <= nr < rows and 0 <= nc < cols and not closed[nr, nc] and grid[nr, nc] < 1:
                    ng = g[r, c] + math.hypot(dr, dc) + alpha * abs(grid[nr, nc] - grid[r, c])
                    if ng < g[nr, nc]:
                        g[nr, nc] = ng
                        f[nr, nc] = ng + abs(nr - goal[0]) + abs(nc - goal[1])


def chomp_loops(grid, start, goal, *, n_points=500, alpha=5.0, lam=20.0, eta=0.0005, n_iter=1000, seed=0):
    """CHOMP with Python loops over the points (the authors' style); returns the final path as a list."""
    import random

    rnd = random.Random(seed)
    rows, cols = len(grid), len(grid[0])
    path = [[start[0] + (goal[0] - start[0]) * i / (n_points - 1),
             start[1] + (goal[1] - start[1]) * i / (n_points - 1)] for i in range(n_points)]
    for _ in range(n_iter):
        kx = [p[:] for p in path]
        for i in range(1, n_points - 1):
            kx[i] = [path[i - 1][d] - 2 * path[i][d] + path[i + 1][d] for d in (0, 1)]
        grad = [[0.0, 0.0] for _ in range(n_points)]
        for i in range(n_points):  # K^T (K xi)
            for d in (0, 1):
                if i in (0, n_points - 1):
                    grad[i][d] += kx[i][d]
                if 1 <= i - 1 < n_points - 1:
                    grad[i][d] += kx[i - 1][d]
                if 1 <= i < n_points - 1:
                    grad[i][d] += -2 * kx[i][d]
                if 1 <= i + 1 < n_points - 1:
                    grad[i][d] += kx[i + 1][d]
        for i in range(1, n_points - 1):
            r = min(max(math.floor(path[i][0] + 0.5), 0), rows - 1)
            c = min(max(math.floor(path[i][1] + 0.5), 0), cols - 1)
            h = grid[r][c]
            if h >= 1:
                t = [rnd.uniform(-1000, 1000), rnd.uniform(-1000, 1000)]
            else:
                dr = (grid[r + 1][c] - grid[r - 1][c]) / 2 if 0 < r < rows - 1 else 0.0
                dc = (grid[r][c + 1] - grid[r][c - 1]) / 2 if 0 < c < cols - 1 else 0.0
                t = [lam * h * dr, lam * h * dc]
            for d in (0, 1):
                path[i][d] -= eta * (alpha * grad[i][d] + t[d])
        for i in range(1, n_points - 1):
            path[i][0] = min(max(path[i][0], 0), rows - 1)
            path[i][1] = min(max(path[i][1], 0), cols - 1)
    return path


def stomp_loops(grid, start, goal, *, n_points=300, n_rollouts=20, noise_std=2.0, lam=10.0, alpha=0.2, step=0.04,
                n_iter=200, seed=0):
    """STOMP with Python loops over rollouts and points (the authors' style); returns the final path."""
    import random

    rnd = random.Random(seed)
    rows, cols = len(grid), len(grid[0])
    taps = [math.exp(-((k - 10) ** 2) / 18.0) for k in range(21)]
    s = sum(taps)
    taps = [t / s for t in taps]
    path = [[start[0] + (goal[0] - start[0]) * i / (n_points - 1),
             start[1] + (goal[1] - start[1]) * i / (n_points - 1)] for i in range(n_points)]
    for _ in range(n_iter):
        rollouts, costs = [], []
        for _k in range(n_rollouts):
            raw = [[rnd.gauss(0, noise_std), rnd.gauss(0, noise_std)] for _ in range(n_points)]
            noise = []
            for i in range(n_points):
                acc = [0.0, 0.0]
                for j in range(21):
                    m = i + j - 10
                    if 0 <= m < n_points:
                        acc[0] += taps[j] * raw[m][0]
                        acc[1] += taps[j] * raw[m][1]
                noise.append(acc)
            noise[0] = [0.0, 0.0]
            noise[-1] = [0.0, 0.0]
            cost = 0.0
            for i in range(1, n_points - 1):
                r = min(max(math.floor(path[i][0] + noise[i][0] + 0.5), 0), rows - 1)
                c = min(max(math.floor(path[i][1] + noise[i][1] + 0.5), 0), cols - 1)
                cost += lam * grid[r][c] ** 2
            for i in range(n_points - 1):
                for d in (0, 1):
                    cost += alpha * (path[i + 1][d] + noise[i + 1][d] - path[i][d] - noise[i][d]) ** 2
            rollouts.append(noise)
            costs.append(cost)
        cmin = min(costs)
        w = [math.exp(-(c - cmin)) for c in costs]
        sw = sum(w)
        for i in range(1, n_points - 1):
            for d in (0, 1):
                path[i][d] += step * sum(w[k] / sw * rollouts[k][i][d] for k in range(n_rollouts))
                path[i][d] = min(max(path[i][d], 0), (rows - 1) if d == 0 else (cols - 1))
    return path
