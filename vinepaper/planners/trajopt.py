r"""CHOMP and STOMP with the settings of the authors' code (docs/model.md#trajopt), vectorised with numpy and seeded.

Both optimise a path of N points (in cells, ``(row, col)``) starting from the straight line, with the
endpoints pinned and the points clipped to the map. ``H(p)`` reads the nearest cell.

CHOMP (functional-gradient descent, [5])::

    U(xi) = alpha/2 |K xi|^2 + lam/2 sum_j H(xi_j)^2
    xi <- xi - eta (alpha K^T K xi + lam H(xi) grad H(xi))        eta = 0.0005, 1000 iterations

with ``K`` the second-difference operator (alpha = 5), ``grad H`` the central-difference gradient of the map
(lam = 20), and on cells at 1.0 a random kick of size ``kick`` instead of the terrain gradient.

STOMP (stochastic, gradient-free, [6]): per iteration, ``K`` = 20 rollouts ``xi + eps_k`` with Gaussian noise
(sigma 2 cells) smoothed by a 21-tap Gaussian kernel (sigma 3); rollout cost
``10 sum H^2 + 0.2 sum |delta xi|^2``; weights ``exp(-(c - c_min))`` normalised; ``xi <- xi + 0.04 sum w_k eps_k``;
200 iterations.
"""

from __future__ import annotations

import time

import numpy as np

from vinepaper.planners.base import PlanResult, check_endpoint
from vinepaper.sim.terrain import RESOLUTION


def _prepare(grid, start, goal):
    grid = np.asarray(getattr(grid, "grid", grid), dtype=np.float64)
    s = np.array(check_endpoint(grid, start, "start"), dtype=np.float64)
    g = np.array(check_endpoint(grid, goal, "goal"), dtype=np.float64)
    return grid, s, g


def _lookup(grid, pts):
    r = np.clip(np.floor(pts[..., 0] + 0.5).astype(np.int64), 0, grid.shape[0] - 1)
    c = np.clip(np.floor(pts[..., 1] + 0.5).astype(np.int64), 0, grid.shape[1] - 1)
    return r, c


def _second_diff(xi):
    """``K xi`` for the operator with identity first and last rows and [1, -2, 1] inside: ``(N, 2)``."""
    out = xi.copy()
    out[1:-1] = xi[:-2] - 2.0 * xi[1:-1] + xi[2:]
    return out


def _second_diff_T(y):
    """``K^T y``."""
    out = np.zeros_like(y)
    out[0] = y[0]
    out[-1] = y[-1]
    inner = y[1:-1]
    out[:-2] += inner
    out[1:-1] += -2.0 * inner
    out[2:] += inner
    return out


def chomp_objective(grid, xi, *, alpha: float = 5.0, lam: float = 20.0) -> float:
    """CHOMP's objective ``alpha/2 |K xi|^2 + lam/2 sum H(xi_j)^2`` over the interior points."""
    grid = np.asarray(getattr(grid, "grid", grid), dtype=np.float64)
    kx = _second_diff(np.asarray(xi, dtype=np.float64))
    r, c = _lookup(grid, xi[1:-1])
    return float(0.5 * alpha * (kx[1:-1] ** 2).sum() + 0.5 * lam * (grid[r, c] ** 2).sum())


def chomp(grid, start, goal, *, n_points: int = 500, alpha: float = 5.0, lam: float = 20.0, eta: float = 0.0005,
          n_iter: int = 1000, kick: float = 1000.0, seed: int = 0) -> PlanResult:
    """CHOMP from the straight line (settings of the authors' code by default).

    :param kick: scale of the random gradient on points that sit on cells at 1.0 (uniform in [-kick, kick];
        the authors' code draws it in [0, kick), always pushing towards +row, +col).
    :return: :class:`PlanResult` with ``cells`` the ``(n_points, 2)`` float path, ``cost`` the final objective,
        ``n_expanded`` the cost evaluations (points x iterations), ``info["objective"]`` per iteration.
    """
    t0 = time.perf_counter()
    grid, s, g = _prepare(grid, start, goal)
    rng = np.random.default_rng(seed)
    rows, cols = grid.shape
    gr = np.zeros_like(grid)
    gc = np.zeros_like(grid)
    gr[1:-1, :] = (grid[2:, :] - grid[:-2, :]) / 2.0
    gc[:, 1:-1] = (grid[:, 2:] - grid[:, :-2]) / 2.0
    xi = np.linspace(s, g, n_points)
    history = np.empty(n_iter + 1)
    history[0] = chomp_objective(grid, xi, alpha=alpha, lam=lam)
    hi = np.array([rows - 1, cols - 1], dtype=np.float64)
    for it in range(n_iter):
        grad = alpha * _second_diff_T(_second_diff(xi))
        r, c = _lookup(grid, xi[1:-1])
        h = grid[r, c]
        terr = lam * h[:, None] * np.stack([gr[r, c], gc[r, c]], axis=1)
        hard = h >= 1.0
        if hard.any():
            terr[hard] = rng.uniform(-kick, kick, (int(hard.sum()), 2))
        grad[1:-1] += terr
        xi = xi - eta * grad
        xi[0], xi[-1] = s, g
        np.clip(xi, 0.0, hi, out=xi)
        history[it + 1] = chomp_objective(grid, xi, alpha=alpha, lam=lam)
    return PlanResult(xi, float(history[-1]), n_points * n_iter, time.perf_counter() - t0, RESOLUTION,
                      info={"planner": "chomp", "objective": history, "seed": seed})


def gaussian_kernel(taps: int = 21, sigma: float = 3.0) -> np.ndarray:
    """A normalised 1-D Gaussian kernel (MATLAB's ``fspecial('gaussian', [taps 1], sigma)``)."""
    x = np.arange(taps) - (taps - 1) / 2
    k = np.exp(-(x**2) / (2 * sigma**2))
    return k / k.sum()


def stomp_cost(grid, paths, *, lam: float = 10.0, alpha: float = 0.2) -> np.ndarray:
    """STOMP's rollout cost ``lam sum H^2 + alpha sum |delta xi|^2`` of paths ``(..., N, 2)`` (interior H)."""
    grid = np.asarray(getattr(grid, "grid", grid), dtype=np.float64)
    paths = np.asarray(paths, dtype=np.float64)
    r, c = _lookup(grid, paths[..., 1:-1, :])
    terrain = lam * (grid[r, c] ** 2).sum(axis=-1)
    smooth = alpha * (np.diff(paths, axis=-2) ** 2).sum(axis=(-1, -2))
    return terrain + smooth


def stomp(grid, start, goal, *, n_points: int = 300, n_rollouts: int = 20, noise_std: float = 2.0,
          kernel_taps: int = 21, kernel_sigma: float = 3.0, lam: float = 10.0, alpha: float = 0.2,
          step: float = 0.04, n_iter: int = 200, seed: int = 0) -> PlanResult:
    """STOMP from the straight line, all rollouts of an iteration as one batch (authors' settings by default).

    :return: :class:`PlanResult` with ``cells`` the ``(n_points, 2)`` float path, ``cost`` its rollout cost,
        ``n_expanded`` the cost evaluations (points x rollouts x iterations), ``info["cost"]`` per iteration.
    """
    from scipy.ndimage import convolve1d

    t0 = time.perf_counter()
    grid, s, g = _prepare(grid, start, goal)
    rng = np.random.default_rng(seed)
    kern = gaussian_kernel(kernel_taps, kernel_sigma)
    hi = np.array([grid.shape[0] - 1, grid.shape[1] - 1], dtype=np.float64)
    xi = np.linspace(s, g, n_points)
    history = np.empty(n_iter + 1)
    history[0] = stomp_cost(grid, xi, lam=lam, alpha=alpha)
    for it in range(n_iter):
        noise = convolve1d(noise_std * rng.standard_normal((n_rollouts, n_points, 2)), kern, axis=1,
                           mode="constant")
        noisy = xi[None] + noise
        noisy[:, 0], noisy[:, -1] = s, g
        cost = stomp_cost(grid, noisy, lam=lam, alpha=alpha)
        w = np.exp(-(cost - cost.min()))
        w /= w.sum()
        xi = xi + step * np.tensordot(w, noisy - xi[None], axes=1)
        xi[0], xi[-1] = s, g
        np.clip(xi, 0.0, hi, out=xi)
        history[it + 1] = stomp_cost(grid, xi, lam=lam, alpha=alpha)
    return PlanResult(xi, float(history[-1]), n_points * n_rollouts * n_iter, time.perf_counter() - t0,
                      RESOLUTION, info={"planner": "stomp", "cost": history, "seed": seed})


def straight_line(grid, start, goal, *, n_points: int = 2) -> PlanResult:
    """The straight segment from start to goal: the geometric lower bound of a route (no search)."""
    t0 = time.perf_counter()
    grid = np.asarray(getattr(grid, "grid", grid))
    s = np.array(check_endpoint(grid, start, "start", blocked_value=None), dtype=np.float64)
    g = np.array(check_endpoint(grid, goal, "goal", blocked_value=None), dtype=np.float64)
    cells = np.linspace(s, g, max(n_points, 2))
    return PlanResult(cells, float(np.hypot(*(g - s))), 0, time.perf_counter() - t0, RESOLUTION,
                      info={"planner": "straight_line"})
