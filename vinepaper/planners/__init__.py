"""Classical planners behind one interface: ``plan(grid, start, goal, ...) -> PlanResult``."""

from .astar import astar, weighted_astar
from .base import PlanningError, PlanResult, plan_route

__all__ = ["PlanResult", "PlanningError", "astar", "plan_route", "weighted_astar"]
