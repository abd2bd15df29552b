"""Agent-free controllers as the episode loop drives them: each robot follows a path of its own, one control step
at a time, inside :func:`vinepaper.experiments.evaluation.drive` — the loop every agent is evaluated by, so a
controller's legs end by the same rules (the MDP's goal radius, leaving the map, a non-finite state, the step
limit; collisions recorded, the robot driving on) and its torques are the protocol's (clipped, rounded).

A controller is a function ``start(path_m, grid, params) -> step``: given robot i's path ``(k, 2)`` [m], the grid it
drives on and the MDP's :class:`~vinepaper.sim.mdp.MDPParams` (its robot, control step and torque limit), it
returns ``step(robot_state) -> torque`` for that robot, holding whatever the controller carries from step to step
(the tracker's closest point, MPPI's nominal sequence and noise generator). :class:`Following` starts one per robot
at the first step, keeps it for the robot's whole path (a waypoint reached on the way restarts nothing) and calls it
on the robots still driving, each with a copy of its state, timing each.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from vinepaper.planners.tracking import TrackerParams, prepare_path, pursuit_step
from vinepaper.sim.robot import RobotParams

Step = Callable[[np.ndarray], np.ndarray]  # robot state (7,) -> torques (4,) [N m]


class Following:
    """N robots, robot i following ``paths[i]`` on ``grids[i]`` with the controller ``start``; a policy of
    :func:`~vinepaper.experiments.evaluation.drive` (``observe_state`` then ``predict``, torques out).

    :param paths: each robot's path ``(k, 2)`` [m], from its start to its goal.
    :param grids: each robot's passability grid.
    :param start: ``start(path_m, grid, params) -> step`` (this module's docstring).
    """

    def __init__(self, paths: Sequence[np.ndarray], grids: Sequence[np.ndarray], start: Callable[..., Step]):
        if len(paths) != len(grids):
            raise ValueError(f"one grid per path: {len(paths)} paths, {len(grids)} grids")
        self.paths, self.grids, self.start = list(paths), list(grids), start
        self.steps: list[Step | None] = [None] * len(self.paths)
        self.seconds = np.zeros(len(self.paths))  # [s] each robot's controller time
        self._seen = None

    def observe_state(self, state, maps, params, active=None) -> None:
        """The robots' :class:`vinepaper.sim.mdp.NavState` before the next :meth:`predict`; ``active``: the robots
        still driving (the others are not computed)."""
        self._seen = (state, params, active)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self._seen is None:
            raise RuntimeError("an agent-free controller needs the robots' states: drive it with "
                               "vinepaper.experiments.evaluation.drive, which calls observe_state() before each step")
        nav, params, active = self._seen
        n = len(self.paths)
        if len(nav.robot) != n:
            raise ValueError(f"{len(nav.robot)} robots driven, but {n} paths to follow")
        todo = np.ones(n, bool) if active is None else np.asarray(active, bool)
        torque = np.zeros((n, 4))
        for i in np.flatnonzero(todo):
            t0 = time.perf_counter()
            if self.steps[i] is None:
                self.steps[i] = self.start(self.paths[i], self.grids[i], params)
            torque[i] = self.steps[i](nav.robot[i].copy())
            self.seconds[i] += time.perf_counter() - t0
        return torque, state


def pursuit(path_m, grid, params: TrackerParams | None = None, robot_params: RobotParams | None = None) -> Step:
    """The pure-pursuit tracker (:func:`~vinepaper.planners.tracking.pursuit_step`) along ``path_m`` as one robot's
    controller of :class:`Following`."""
    path, s_along = prepare_path(path_m)
    tp, rp = params or TrackerParams(), robot_params or RobotParams()
    idx = 0

    def step(robot_state):
        nonlocal idx
        p = pursuit_step(robot_state, path, s_along, idx, grid=grid, params=tp, robot_params=rp)
        idx = p.idx
        return p.torque

    return step
