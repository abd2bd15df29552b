"""The classical baselines on the test scenarios: each planner's route and its geometric metrics. The executed
trajectories (the tracker driving a route through the episode loop, and their metrics) are added by
:func:`vinepaper.experiments.baselines.run_baselines`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinepaper.planners import PlanningError, PlanResult, get_planner, plan_route, tracking
from vinepaper.sim import metrics
from vinepaper.sim.scenarios import Scenario


@dataclass(frozen=True)
class BaselineRun:
    """One planner on one scenario: the plan, its metrics, and (where it was driven) the executed trajectory with
    its metrics."""

    scenario: str
    planner: str
    plan: PlanResult | None
    geometric: metrics.RouteMetrics | None
    executed: tracking.TrackResult | None = None
    executed_metrics: metrics.RouteMetrics | None = None
    error: str = ""

    def row(self) -> dict:
        """A flat table row."""
        out = {"scenario": self.scenario, "planner": self.planner, "ok": self.plan is not None}
        if self.plan is not None:
            out.update({"runtime_s": self.plan.runtime_s, "evaluations": self.plan.n_expanded})
        if self.geometric is not None:
            out.update({f"geo_{k}": v for k, v in self.geometric.as_dict().items()})
        if self.executed_metrics is not None:
            out.update({f"exec_{k}": v for k, v in self.executed_metrics.as_dict().items()})
            out["exec_reached"] = self.executed.reached
            out["exec_end_reason"] = self.executed.end_reason
        return out


def run_baselines(scenario: Scenario, planners=None, *, planner_kwargs: dict | None = None,
                  seed: int = 0) -> list[BaselineRun]:
    """Plan the scenario's waypoint route with each of ``planners`` (default: the registered baselines,
    :data:`vinepaper.planners.BASELINES`) and measure it; a route a planner cannot plan is a run with its error.

    Geometric metrics sample the path densely (every 0.05 m) so that straight segments are measured along
    their length. (:func:`vinepaper.experiments.baselines.run_baselines` also drives the executed planners' routes.)
    """
    from vinepaper.planners import BASELINES, warmup

    planners = tuple(BASELINES if planners is None else planners)
    warmup()
    grid = scenario.map.grid
    runs = []
    for name in planners:
        kwargs = dict((planner_kwargs or {}).get(name, {}))
        if name in ("chomp", "stomp"):
            kwargs.setdefault("seed", seed)
        try:
            plan = plan_route(get_planner(name), grid, scenario.waypoints, **kwargs)
        except PlanningError as exc:
            runs.append(BaselineRun(scenario.name, name, None, None, error=str(exc)))
            continue
        geo = metrics.route_metrics(grid, densify(plan.points, 0.05))
        geo = metrics.RouteMetrics(metrics.path_length(plan.points), geo.avg_impassability_pct,
                                   geo.max_impassability_pct, len(plan.cells) - 1, geo.collision_steps)
        runs.append(BaselineRun(scenario.name, name, plan, geo))
    return runs


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points along the polyline ``points`` ``(n, 2)`` at most ``spacing`` apart (vertices kept)."""
    points = np.asarray(points, dtype=np.float64)
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        k = max(int(np.ceil(np.hypot(*(b - a)) / spacing)), 1)
        out.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
    return np.concatenate(out)
