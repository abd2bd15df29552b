"""Classical planners behind one interface: ``plan(grid, start, goal, ...) -> PlanResult``.

``PLANNERS`` maps a name to each planner, for loops and for :func:`plan_route`.
"""

from vinepaper.planners.astar import astar, weighted_astar
from vinepaper.planners.base import PlanningError, PlanResult, plan_route
from vinepaper.planners.trajopt import chomp, chomp_objective, stomp, stomp_cost, straight_line

PLANNERS = {
    "astar": astar,
    "weighted_astar": weighted_astar,
    "chomp": chomp,
    "stomp": stomp,
    "straight_line": straight_line,
}


def warmup() -> None:
    """Load (or compile) the compiled search once, so that timings measure planning, not numba."""
    import numpy as np

    weighted_astar(np.zeros((3, 3)), (0, 0), (2, 2))


def get_planner(name: str):
    """The planner called ``name``; an unknown name lists the known ones."""
    try:
        return PLANNERS[name]
    except KeyError:
        from vinepaper.config import did_you_mean

        raise ValueError(f"unknown planner {name!r}.{did_you_mean(name, PLANNERS)} Use one of {', '.join(PLANNERS)}") \
            from None


__all__ = ["PLANNERS", "PlanResult", "PlanningError", "astar", "chomp", "chomp_objective", "get_planner",
           "plan_route", "stomp", "stomp_cost", "straight_line", "warmup", "weighted_astar"]
