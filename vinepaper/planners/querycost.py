"""What a query costs: planner runtime and cost evaluations as the route grows, and after a map change.

The paper's argument (Secs. 1, 3.4) is cost: CHOMP and STOMP resolve a whole route before the robot moves
and again whenever the map changes, while a policy pays a fixed price per control step. These functions
measure the planners' side on the aerial map; :func:`vinepaper.agents.networks.policy_step_cost` measures the
per-step price of a network of a learned agent's size, so both can be drawn on one axis.
"""

from __future__ import annotations

import time

import numpy as np

from vinepaper.planners import PlanningError, get_planner, plan_route
from vinepaper.sim.metrics import path_length
from vinepaper.sim.terrain import RESOLUTION, surveyed_mask


def straight_routes(grid, lengths_m, *, leg_m: float = 10.0, seed: int = 0, tries: int = 3000,
                    snap_m: float = 1.0) -> dict:
    """For each length, a route of about that straight-line length inside the surveyed field, split into legs of
    at most ``leg_m`` metres. Each waypoint is snapped to the nearest free cell (no impassable cell in its
    hitbox) within ``snap_m``, and weighted A* must connect them.

    :return: ``{length_m: (k, 2) int waypoint cells}``.
    """
    from scipy.ndimage import distance_transform_edt, maximum_filter

    from vinepaper.planners import weighted_astar

    grid = np.asarray(getattr(grid, "grid", grid))
    field = surveyed_mask(grid)
    free = field & (maximum_filter(grid, size=5, mode="constant", cval=1.0) < 1.0)
    dist, (near_r, near_c) = distance_transform_edt(~free, return_indices=True)
    rows, cols = grid.shape
    rng = np.random.default_rng(seed)
    out = {}
    for length in lengths_m:
        n_legs = max(1, int(np.ceil(length / leg_m)))
        for _ in range(tries):
            a = np.array([rng.integers(rows), rng.integers(cols)])
            ang = rng.uniform(0, 2 * np.pi)
            b = a + np.round(length / RESOLUTION * np.array([np.cos(ang), np.sin(ang)])).astype(int)
            pts = np.round(np.linspace(a, b, n_legs + 1)).astype(int)
            if (pts < 0).any() or (pts[:, 0] >= rows).any() or (pts[:, 1] >= cols).any():
                continue
            if not field[pts[:, 0], pts[:, 1]].all() or (dist[pts[:, 0], pts[:, 1]] * RESOLUTION > snap_m).any():
                continue
            pts = np.stack([near_r[pts[:, 0], pts[:, 1]], near_c[pts[:, 0], pts[:, 1]]], axis=1)
            try:
                plan_route(weighted_astar, grid, pts)
            except PlanningError:
                continue
            out[float(length)] = pts
            break
        else:
            raise PlanningError(f"no straight route of {length} m with free, connected waypoints; try another seed")
    return out


def query_cost(grid, waypoints, planners=("weighted_astar", "chomp", "stomp"), **kwargs) -> list[dict]:
    """Run each planner over the route; one row per planner: runtime [s], cost evaluations, path length [m]."""
    from vinepaper.planners import warmup

    warmup()
    rows = []
    for name in planners:
        try:
            res = plan_route(get_planner(name), grid, waypoints, **kwargs.get(name, {}))
            rows.append({"planner": name, "runtime_s": res.runtime_s, "evaluations": res.n_expanded,
                         "path_length_m": path_length(res.points), "ok": True})
        except PlanningError as exc:
            rows.append({"planner": name, "runtime_s": np.nan, "evaluations": 0, "path_length_m": np.nan,
                         "ok": False, "error": str(exc)})
    return rows


def length_sweep(grid, lengths_m=(5, 10, 20, 40, 80, 120), planners=("weighted_astar", "chomp", "stomp"), *,
                 seed: int = 0, leg_m: float = 10.0) -> list[dict]:
    """:func:`query_cost` over routes of growing straight-line length; one row per (length, planner)."""
    routes = straight_routes(grid, lengths_m, seed=seed, leg_m=leg_m)
    rows = []
    for length, wps in routes.items():
        for row in query_cost(grid, wps, planners):
            rows.append({"route_m": length, "legs": len(wps) - 1, **row})
    return rows


def replanning_cost(grid, waypoints, planners=("weighted_astar", "chomp", "stomp"), *, patch_m: float = 1.0,
                    seed: int = 0) -> list[dict]:
    """Cost of re-planning after a local map change: an impassable ``patch_m`` square dropped on the first
    planner's path half-way along the middle leg. Per planner: the whole route re-solved, and only the legs
    whose straight segment passes near the change.
    """
    grid = np.array(getattr(grid, "grid", grid), dtype=np.float32)
    waypoints = np.asarray(waypoints)
    k_mid = (len(waypoints) - 1) // 2
    leg = get_planner(planners[0])(grid, waypoints[k_mid], waypoints[k_mid + 1])
    mid = np.round(leg.cells[len(leg.cells) // 2]).astype(int)
    half = max(1, int(round(patch_m / RESOLUTION / 2)))
    changed = grid.copy()
    r0, c0 = max(mid[0] - half, 0), max(mid[1] - half, 0)
    changed[r0 : mid[0] + half + 1, c0 : mid[1] + half + 1] = 1.0
    for w in waypoints:  # never block a waypoint or its hitbox
        changed[max(w[0] - 2, 0) : w[0] + 3, max(w[1] - 2, 0) : w[1] + 3] = grid[
            max(w[0] - 2, 0) : w[0] + 3, max(w[1] - 2, 0) : w[1] + 3]
    # legs near the change
    a, b = waypoints[:-1].astype(float), waypoints[1:].astype(float)
    ab = b - a
    u = np.clip(((mid - a) * ab).sum(1) / np.maximum((ab**2).sum(1), 1e-9), 0, 1)
    near = np.hypot(*(a + u[:, None] * ab - mid).T) <= 2 * half + 10
    rows = []
    for name in planners:
        planner = get_planner(name)
        t0 = time.perf_counter()
        try:
            full = plan_route(planner, changed, waypoints)
            t_full, ok = time.perf_counter() - t0, True
            evals_full = full.n_expanded
        except PlanningError:
            t_full, ok, evals_full = time.perf_counter() - t0, False, 0
        t0 = time.perf_counter()
        evals_local = 0
        for k in np.flatnonzero(near):
            try:
                evals_local += planner(changed, waypoints[k], waypoints[k + 1]).n_expanded
            except PlanningError:
                ok = False
        rows.append({"planner": name, "full_replan_s": t_full, "full_evaluations": evals_full,
                     "local_replan_s": time.perf_counter() - t0, "local_evaluations": evals_local,
                     "legs_replanned": int(near.sum()), "legs": len(waypoints) - 1, "ok": ok})
    return rows
