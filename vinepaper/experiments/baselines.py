"""Notebook 03's classical baselines, planned and driven: each planner's route on a test scenario with its geometric
metrics (:func:`vinepaper.planners.baselines.run_baselines`), and the executed ones' routes driven by the
pure-pursuit tracker through the episode loop every agent is evaluated by
(:func:`vinepaper.experiments.evaluation.drive`, the test protocol: ``docs/model.md#test-protocol``), so an
executed plan starts, ends and is measured by the agents' rules.

:func:`follow_paths` and :func:`follow_legs` are that loop for any agent-free controller on one grid (the tracker,
MPPI, a registered one: :mod:`vinepaper.planners.following`): the robots follow their paths through their
waypoints, all at once.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vinepaper.planners.baselines import BaselineRun
from vinepaper.planners.baselines import run_baselines as plan_baselines
from vinepaper.planners.following import Following
from vinepaper.sim import mdp, metrics
from vinepaper.sim.scenarios import Scenario
from vinepaper.sim.terrain import MapStack


def follow_paths(start, paths, grid, chains=None, *, params: mdp.MDPParams | None = None,
                 max_steps: int | None = None, until: str = "route"):
    """Robots following ``paths`` (each ``(k, 2)`` [m]) on ``grid`` with the agent-free controller ``start``
    (``start(path_m, grid, params) -> step``, :mod:`vinepaper.planners.following`), all at once through the episode
    loop, robot i from ``chains[i][0]`` (heading pi/2, at rest) through ``chains[i][1:]`` ([m]; default: each path's
    first and last point), one controller for its whole path (:func:`follow_legs` restarts it leg by leg).

    :param max_steps: the step limit (default: the test protocol's, ``until="route"``; the MDP's with
        ``until="episode"``).
    :return: ``(drives, following)``: one :class:`~vinepaper.experiments.evaluation.Drive` per robot, and the
        :class:`~vinepaper.planners.following.Following` that drove them (its ``seconds``: each robot's controller
        time).
    """
    paths = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in paths]
    if chains is None:
        chains = [np.stack([p[0], p[-1]]) for p in paths]
    return follow_legs(start, [[p] for p in paths], grid, chains, params=params, max_steps=max_steps, until=until)


def follow_legs(start, legs, grid, chains=None, *, params: mdp.MDPParams | None = None,
                max_steps: int | None = None, until: str = "route"):
    """:func:`follow_paths` with each robot's path given leg by leg: ``legs[i]`` holds one path per leg of
    ``chains[i]`` (default: from the first leg's first point through each leg's last), and the robot's controller
    starts again on the next leg's path when the episode loop makes the next waypoint active (as an agent's goal
    moves on), so it aims at every waypoint rather than cutting past one. (One path for several legs is never
    restarted.)"""
    from vinepaper.experiments import evaluation

    legs = [[np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in robot] for robot in legs]
    if any(not robot for robot in legs):
        raise ValueError("each robot needs at least one path to follow")
    if chains is None:
        chains = [np.stack([robot[0][0], *(p[-1] for p in robot)]) for robot in legs]
    if len(chains) != len(legs):
        raise ValueError(f"one chain of waypoints per path: {len(legs)} paths, {len(chains)} chains")
    for robot, chain in zip(legs, chains, strict=True):
        if len(robot) > 1 and len(robot) != len(chain) - 1:
            raise ValueError(f"a path per leg: {len(robot)} paths for a chain of {len(chain) - 1} legs")
    grid = np.asarray(getattr(grid, "grid", grid))
    following = _LegByLeg(legs, [grid] * len(legs), start)
    drives = evaluation.drive(following, MapStack([grid]), np.zeros(len(legs), dtype=np.int64), chains,
                              max_steps=max_steps, params=params, until=until, reset_state=False)
    return drives, following


class _LegByLeg(Following):
    """:class:`~vinepaper.planners.following.Following` whose robot i follows ``legs[i][k]`` while waypoint k + 1 is
    its active goal: when the loop moves a robot's goal on, its controller is started again on the next leg."""

    def __init__(self, legs, grids, start):
        super().__init__([robot[0] for robot in legs], grids, start)
        self.legs, self.leg = legs, [0] * len(legs)
        self._goal = None

    def observe_state(self, state, maps, params, active=None) -> None:
        goal = np.array(state.goal, dtype=np.float64)
        if self._goal is not None:
            for i in np.flatnonzero((goal != self._goal).any(axis=1)):
                if self.leg[i] + 1 < len(self.legs[i]):
                    self.leg[i] += 1
                    self.paths[i] = self.legs[i][self.leg[i]]
                    self.steps[i] = None  # started on its next leg at its next step
        self._goal = goal
        super().observe_state(state, maps, params, active)


def run_baselines(scenario: Scenario, planners=None, *, execute=None, planner_kwargs: dict | None = None,
                  tracker=None, seed: int = 0) -> list[BaselineRun]:
    """Plan the scenario's waypoint route with each of ``planners`` (default: the registered baselines,
    :data:`vinepaper.planners.BASELINES`) and measure it (:func:`vinepaper.planners.baselines.run_baselines`), then
    drive the plans of the ``execute`` ones (default: :data:`vinepaper.planners.EXECUTED`) with the pure-pursuit
    tracker, all at once, by the test protocol: from the first waypoint, at rest, heading pi/2, through every
    waypoint of the scenario until the last, leaving the map, a non-finite state or the step limit. The tracker
    follows the plan leg by leg (:func:`follow_legs`): each waypoint must be reached within the MDP's acceptance
    radius, as an agent's.

    Executed metrics use the robot's states, one per control step, as the learned agents' do.

    :param tracker: the tracker's :class:`~vinepaper.planners.tracking.TrackerParams` (default: the benchmark's,
        clipped to the MDP's torque limit); its ``goal_radius`` and ``max_steps`` play no part (the loop's
        acceptance radius and step limit do).
    """
    from vinepaper.planners import EXECUTED
    from vinepaper.planners.tracking import TrackResult, distance_to_polyline, prepare_path

    runs = plan_baselines(scenario, planners, planner_kwargs=planner_kwargs, seed=seed)
    execute = tuple(EXECUTED if execute is None else execute)
    todo = [i for i, r in enumerate(runs) if r.planner in execute and r.plan is not None]
    if not todo:
        return runs
    grid = scenario.map.grid
    drives, _ = follow_legs(_tracker(tracker), [_legs_of(runs[i].plan) for i in todo], grid,
                            [scenario.waypoints_m] * len(todo))
    out = list(runs)
    for i, d in zip(todo, drives, strict=True):
        path, _ = prepare_path(runs[i].plan.points)
        executed = TrackResult(d.states, d.actions, d.finished, distance_to_polyline(d.states[:, :2], path),
                               d.end_reason)
        out[i] = replace(runs[i], executed=executed, executed_metrics=metrics.route_metrics(grid, executed.points))
    return out


def _legs_of(plan) -> list[np.ndarray]:
    """A route's plan leg by leg (:func:`vinepaper.planners.plan_route` keeps its legs), else as one path."""
    parts = (plan.info or {}).get("legs")
    return [p.points for p in parts] if parts else [plan.points]


def _tracker(params):
    """The tracker as a controller of :func:`follow_paths`: the benchmark's (``params`` None) or with ``params``."""
    from vinepaper.experiments.controllers import CONTROLLERS
    from vinepaper.planners.following import pursuit

    if params is None:
        return CONTROLLERS["tracker"].start
    return lambda path_m, grid, mdp_params: pursuit(path_m, grid, params, mdp_params.robot)
