"""Demonstrations for the off-policy agents' warm-up: the robots driven along weighted-A* routes by the
pure-pursuit tracker (:mod:`vinepaper.planners.tracking`) instead of by random torques.

Used by the labelled TD3 variant with ``warmup="tracker"``: the replay buffer then starts with
episodes that reach their goals, which random torques almost never do. The MDP, its reward and the agent's
update are unchanged; only where the first ``learning_starts`` transitions come from differs.

:class:`TrackerWarmup` acts for every robot of a VecEnv: when a robot's episode starts, it plans weighted A*
on the robot's segment from its start cell to its goal cell, has the tracker drive that path on the robot model
(the same dynamics the MDP steps), and then replays the tracker's torques one control step at a time. A robot
whose route cannot be planned, or whose replay runs out before the MDP ends the episode, gets zero torques.
"""

from __future__ import annotations

import numpy as np

from vinepaper.planners import PlanningError, weighted_astar
from vinepaper.planners.tracking import TrackerParams, track_path
from vinepaper.sim.layout import ACTION_DIM


class TrackerWarmup:
    """``act(env, starts) -> (n, 4)`` torques: the tracker's plan for each robot of ``env``.

    :param env: the training VecEnv (its ``state`` and ``task`` are read through ``get_attr``).
    :param params: the tracker's settings.
    """

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._plans: dict[tuple, np.ndarray] = {}  # (segment, start cell, goal cell) -> path [m]
        self._queue: list[np.ndarray] = []
        self._t: np.ndarray | None = None
        self.episodes = 0
        self.failed = 0

    def get_runtime(self) -> dict:
        """Each robot's replay queue and position in it (for an exact resume inside the warm-up)."""
        return {"queue": list(self._queue), "t": self._t, "episodes": self.episodes, "failed": self.failed}

    def set_runtime(self, data: dict) -> None:
        self._queue = [np.array(q) for q in data["queue"]]
        self._t = None if data["t"] is None else np.array(data["t"])
        self.episodes, self.failed = int(data["episodes"]), int(data["failed"])

    def _path(self, seg, start_m, goal_m) -> np.ndarray | None:
        res = seg.map.resolution
        a = tuple(int(v) for v in np.floor(np.asarray(start_m) / res + 0.5))
        b = tuple(int(v) for v in np.floor(np.asarray(goal_m) / res + 0.5))
        key = (seg.name, a, b)
        if key not in self._plans:
            try:
                self._plans[key] = weighted_astar(seg.map.grid, a, b).points
            except PlanningError:
                self._plans[key] = None
        return self._plans[key]

    def act(self, env, starts: np.ndarray) -> np.ndarray:
        state = env.get_attr("state", indices=[0])[0]
        task = env.get_attr("task", indices=[0])[0]
        n = len(state)
        if self._t is None or len(self._queue) != n:
            self._queue = [np.zeros((0, ACTION_DIM))] * n
            self._t = np.zeros(n, dtype=np.int64)
            starts = np.ones(n, dtype=bool)
        for i in np.flatnonzero(starts):
            seg = task.segments[int(state.map_id[i])]
            path = self._path(seg, state.robot[i, :2], state.goal[i])
            self.episodes += 1
            if path is None or len(path) < 2:
                self.failed += 1
                self._queue[i] = np.zeros((0, ACTION_DIM))
            else:
                path = np.vstack([state.robot[i, :2], path[1:]])  # from where the robot is
                run = track_path(path, float(state.robot[i, 2]), grid=seg.map.grid, params=self.params)
                self._queue[i] = run.torques
            self._t[i] = 0
        out = np.zeros((n, ACTION_DIM), dtype=np.float32)
        for i in range(n):
            q, t = self._queue[i], self._t[i]
            if t < len(q):
                out[i] = q[t]
            self._t[i] = t + 1
        return out
