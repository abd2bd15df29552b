"""Classical planners behind one interface: ``plan(grid, start, goal, ...) -> PlanResult``.

``PLANNERS`` maps a name to each planner, for loops and for :func:`plan_route`. A new planner is added in one place,
:func:`register_planner`, and appears in notebook 03's baselines (:data:`BASELINES`; driven by the tracker where
:data:`EXECUTED`) and, where asked, in the benchmark's per-leg planner table (:data:`BENCHMARK_PLANNERS`)::

    from vinepaper import planners

    def diagonal(grid, start, goal):  # any function of (grid, start, goal) -> PlanResult
        return planners.straight_line(grid, start, goal, n_points=20)

    planners.register_planner("diagonal", diagonal, executed=True, benchmark=True)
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
#: The baselines notebook 03 plans every test scenario with (Table 1's planners), in the tables' order.
BASELINES = ["weighted_astar", "astar", "chomp", "stomp", "straight_line"]
#: The baselines whose plans the pure-pursuit tracker also drives (A* is weighted A*'s path at w = 1; the
#: straight line is the geometric lower bound, not a plan to drive).
EXECUTED = ["weighted_astar", "chomp", "stomp"]
#: The planners measured on every benchmark leg (paths, not driven): weighted A*, whose path every agent-free
#: controller and the hybrid follow, and the straight line, the lower bound.
BENCHMARK_PLANNERS = ["weighted_astar", "straight_line"]
DEFAULT_PLANNERS = tuple(PLANNERS)


def register_planner(name: str, plan, *, executed: bool = False, benchmark: bool = False) -> None:
    """Make ``plan`` (``plan(grid, start, goal) -> PlanResult``) a planner called ``name``: one of notebook 03's
    baselines, driven by the tracker if ``executed``, and measured on every benchmark leg if ``benchmark``.

    :raises ValueError: ``name`` is not an identifier or is already a planner's."""
    if not name.isidentifier() or name in PLANNERS:
        raise ValueError(f"a planner's name must be a new identifier, got {name!r} (taken: {', '.join(PLANNERS)})")
    if not callable(plan):
        raise TypeError(f"a planner is a function plan(grid, start, goal) -> PlanResult, got {type(plan).__name__}")
    PLANNERS[name] = plan
    BASELINES.append(name)
    for on, names in ((executed, EXECUTED), (benchmark, BENCHMARK_PLANNERS)):
        if on:
            names.append(name)


def unregister_planner(name: str) -> None:
    """Remove a planner registered beyond the defaults (a test's, say)."""
    if name in DEFAULT_PLANNERS:
        raise ValueError(f"{name!r} is one of vinepaper's own planners and stays registered")
    PLANNERS.pop(name, None)
    for names in (BASELINES, EXECUTED, BENCHMARK_PLANNERS):
        if name in names:
            names.remove(name)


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


__all__ = ["BASELINES", "BENCHMARK_PLANNERS", "EXECUTED", "PLANNERS", "PlanResult", "PlanningError", "astar", "chomp",
           "chomp_objective", "get_planner", "plan_route", "register_planner", "stomp", "stomp_cost", "straight_line",
           "unregister_planner", "warmup", "weighted_astar"]
