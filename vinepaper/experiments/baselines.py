"""Notebook 03's classical baselines, planned and driven: each planner's route on a test scenario with its geometric
metrics (:func:`vinepaper.planners.baselines.run_baselines`), and the executed ones' routes driven by the
pure-pursuit tracker through the episode loop every agent is evaluated by
(:func:`vinepaper.experiments.evaluation.drive`, the test protocol: ``docs/model.md#test-protocol``), so an
executed plan starts, ends and is measured by the agents' rules.

:func:`follow_paths` is that loop for any agent-free controller on one grid (the tracker, MPPI, a registered one:
:mod:`vinepaper.planners.following`): the robots follow their paths through their waypoints, all at once.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vinepaper.planners.baselines import BaselineRun
from vinepaper.planners.baselines import run_baselines as plan_baselines
from vinepaper.sim import mdp, metrics
from vinepaper.sim.scenarios import Scenario
from vinepaper.sim.terrain import MapStack


def follow_paths(start, paths, grid, chains=None, *, params: mdp.MDPParams | None = None,
                 max_steps: int | None = None, until: str = "route"):
    """Robots following ``paths`` (each ``(k, 2)`` [m]) on ``grid`` with the agent-free controller ``start``
    (``start(path_m, grid, params) -> step``, :mod:`vinepaper.planners.following`), all at once through the episode
    loop, robot i from ``chains[i][0]`` (heading pi/2, at rest) through ``chains[i][1:]`` ([m]; default: each path's
    first and last point), the controller kept for the whole chain.

    :param max_steps: the step limit (default: the test protocol's, ``until="route"``; the MDP's with
        ``until="episode"``).
    :return: ``(drives, following)``: one :class:`~vinepaper.experiments.evaluation.Drive` per robot, and the
        :class:`~vinepaper.planners.following.Following` that drove them (its ``seconds``: each robot's controller
        time).
    """
    from vinepaper.experiments import evaluation
    from vinepaper.planners.following import Following

    paths = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in paths]
    if chains is None:
        chains = [np.stack([p[0], p[-1]]) for p in paths]
    if len(chains) != len(paths):
        raise ValueError(f"one chain of waypoints per path: {len(paths)} paths, {len(chains)} chains")
    grid = np.asarray(getattr(grid, "grid", grid))
    following = Following(paths, [grid] * len(paths), start)
    drives = evaluation.drive(following, MapStack([grid]), np.zeros(len(paths), dtype=np.int64), chains,
                              max_steps=max_steps, params=params, until=until, reset_state=False)
    return drives, following


def run_baselines(scenario: Scenario, planners=None, *, execute=None, planner_kwargs: dict | None = None,
                  tracker=None, seed: int = 0) -> list[BaselineRun]:
    """Plan the scenario's waypoint route with each of ``planners`` (default: the registered baselines,
    :data:`vinepaper.planners.BASELINES`) and measure it (:func:`vinepaper.planners.baselines.run_baselines`), then
    drive the plans of the ``execute`` ones (default: :data:`vinepaper.planners.EXECUTED`) with the pure-pursuit
    tracker, all at once, by the test protocol: from the first waypoint, at rest, heading pi/2, through every
    waypoint of the scenario until the last, leaving the map, a non-finite state or the step limit.

    Executed metrics use the robot's states, one per control step, as the learned agents' do.

    :param tracker: the tracker's :class:`~vinepaper.planners.tracking.TrackerParams` (default: the benchmark's,
        clipped to the MDP's torque limit).
    """
    from vinepaper.planners import EXECUTED
    from vinepaper.planners.tracking import TrackResult, distance_to_polyline, prepare_path

    runs = plan_baselines(scenario, planners, planner_kwargs=planner_kwargs, seed=seed)
    execute = tuple(EXECUTED if execute is None else execute)
    todo = [i for i, r in enumerate(runs) if r.planner in execute and r.plan is not None]
    if not todo:
        return runs
    grid = scenario.map.grid
    drives, _ = follow_paths(_tracker(tracker), [runs[i].plan.points for i in todo], grid,
                             [scenario.waypoints_m] * len(todo))
    out = list(runs)
    for i, d in zip(todo, drives, strict=True):
        path, _ = prepare_path(runs[i].plan.points)
        executed = TrackResult(d.states, d.actions, d.finished, distance_to_polyline(d.states[:, :2], path),
                               d.end_reason)
        out[i] = replace(runs[i], executed=executed, executed_metrics=metrics.route_metrics(grid, executed.points))
    return out


def _tracker(params):
    """The tracker as a controller of :func:`follow_paths`: the benchmark's (``params`` None) or with ``params``."""
    from vinepaper.experiments.controllers import CONTROLLERS
    from vinepaper.planners.following import pursuit

    if params is None:
        return CONTROLLERS["tracker"].start
    return lambda path_m, grid, mdp_params: pursuit(path_m, grid, params, mdp_params.robot)
