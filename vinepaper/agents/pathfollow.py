"""Path-conditioned control (beyond the paper, ``docs/model.md#path-conditioned``): a policy that sees weighted A*'s
path of its leg and the pure-pursuit tracker's action, and drives the robot through the paper's MDP.

Two ways to act, one observation:

* ``"residual"`` — the torque is the tracker's plus a bounded learned residual: ``tau = clip(tau_tracker +
  bound x a, -10, 10)`` for an action ``a`` in ``[-1, 1]^4`` (residual policy learning, Silver et al. 2018;
  Johannink et al. 2019). With ``a = 0`` the robot drives exactly as the tracker's control law (a test checks it).
* ``"path"`` — the torque is the action alone, ``tau = 10 a`` (the same observation without the residual
  structure: what that structure contributes).

The observation is the MDP's 407 values (eq. 6) and :data:`PATH_DIM` more (:func:`path_features`): the tracker's
lookahead point and the next :data:`N_AHEAD` path points every :data:`AHEAD_M` m in the robot's frame, the signed
cross-track error and the heading error against the path's tangent, and the tracker's four torques. The path is
planned at every reset, from the start to the goal, by weighted A* on the robot's segment (the benchmark's
planner); where none exists the straight line stands in.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vinepaper.planners import PlanningError, weighted_astar
from vinepaper.planners.tracking import Pursuit, TrackerParams, prepare_path, pursuit_step
from vinepaper.sim.layout import ACTION_DIM
from vinepaper.sim.terrain import world_to_cell

N_AHEAD = 5  # path points ahead in the observation
AHEAD_M = 1.0  # [m] their spacing along the path
PATH_DIM = 2 + 1 + 1 + 2 * N_AHEAD + ACTION_DIM  # 18
MODES = ("residual", "path")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def path_features(robot_state, path: np.ndarray, s_along: np.ndarray, p: Pursuit, *,
                  torque_limit: float = 10.0, lookahead: float = 0.6) -> np.ndarray:
    """The :data:`PATH_DIM` path-relative features of a robot at ``robot_state`` (x, y, theta, ...) following
    ``path`` (with its arc length ``s_along``, :func:`vinepaper.planners.tracking.prepare_path`), given the
    tracker's step ``p`` from that state:

    ``[lookahead point (2) / lookahead, cross-track error [m], heading error / pi, next N_AHEAD path points (2 each)
    / (N_AHEAD AHEAD_M), tracker torques (4) / torque_limit]``, points in the robot's frame (x forward, y left).
    The cross-track error is positive with the path to the robot's right; the heading error is the path tangent's
    angle at the closest point less the heading, wrapped to [-pi, pi)."""
    x, y, th = float(robot_state[0]), float(robot_state[1]), float(robot_state[2])
    c, s = math.cos(th), math.sin(th)

    def local(px, py):
        dx, dy = px - x, py - y
        return c * dx + s * dy, -s * dx + c * dy

    i, n = p.idx, len(path)
    j0, j1 = (i, i + 1) if i + 1 < n else (max(i - 1, 0), i)
    tx, ty = path[j1] - path[j0]
    norm = math.hypot(tx, ty)
    if norm > 0:
        cross = (tx * (y - path[i, 1]) - ty * (x - path[i, 0])) / norm  # > 0: the robot left of the path
        heading = _wrap(math.atan2(ty, tx) - th)
    else:  # a one-point path
        cross, heading = 0.0, 0.0
    marks = np.minimum(s_along[i] + AHEAD_M * np.arange(1, N_AHEAD + 1), s_along[-1])
    ahead = [v for m in marks for v in local(np.interp(m, s_along, path[:, 0]), np.interp(m, s_along, path[:, 1]))]
    la = local(*p.lookahead)
    return np.array([la[0] / lookahead, la[1] / lookahead, cross, heading / math.pi,
                     *(np.asarray(ahead) / (N_AHEAD * AHEAD_M)), *(p.torque / torque_limit)], dtype=np.float64)


def plan_path(grid, start_m, goal_m, resolution: float) -> np.ndarray:
    """Weighted A*'s path [m] from ``start_m`` to ``goal_m`` on ``grid``, from the start itself to the goal itself;
    the straight line where weighted A* finds none."""
    a = tuple(int(v) for v in world_to_cell(*start_m, resolution))
    b = tuple(int(v) for v in world_to_cell(*goal_m, resolution))
    try:
        pts = weighted_astar(grid, a, b).points
    except PlanningError:
        pts = np.empty((0, 2))
    return np.concatenate([np.asarray(start_m, dtype=np.float64)[None], pts[1:-1],
                           np.asarray(goal_m, dtype=np.float64)[None]])


class PathFollowEnv(gym.Env):
    """The paper's MDP (:class:`vinepaper.sim.env.VineyardNavEnv`, which it wraps: the same rewards, episode ends
    and resets) with a path-conditioned observation and action (module docstring).

    :param env: the MDP environment (a ``VineyardNavEnv``).
    :param mode: ``"residual"`` or ``"path"``.
    :param bound: [N m] the residual's bound per motor (``"residual"`` only).
    :param tracker: the tracker's settings.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, env, mode: str = "residual", *, bound: float = 3.0, tracker: TrackerParams | None = None):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")
        if not (math.isfinite(bound) and bound > 0):
            raise ValueError(f"the residual's bound must be a positive torque in N m, got {bound!r}")
        self.env, self.mode, self.bound = env, mode, float(bound)
        self.tracker = tracker or TrackerParams(torque_limit=env.params.action_limit)
        inner = env.observation_space
        big = np.full(PATH_DIM, np.inf, dtype=np.float32)
        self.observation_space = spaces.Box(np.concatenate([inner.low, -big]), np.concatenate([inner.high, big]),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self.render_mode = env.render_mode
        self.path = self.s_along = self.pursuit = None
        self._idx = 0

    @property
    def grid(self):
        return self.env.task.segments[int(self.env.state.map_id[0])].map.grid

    def _follow(self, obs) -> np.ndarray:
        robot_state = self.env.state.robot[0]
        self.pursuit = pursuit_step(robot_state, self.path, self.s_along, self._idx, grid=self.grid,
                                    params=self.tracker, robot_params=self.env.params.robot)
        self._idx = self.pursuit.idx
        feats = path_features(robot_state, self.path, self.s_along, self.pursuit,
                              torque_limit=self.tracker.torque_limit, lookahead=self.tracker.lookahead)
        return np.concatenate([obs, feats]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.env.reset(seed=seed, options=options)
        s = self.env.state
        path = plan_path(self.grid, s.robot[0, :2], s.goal[0], self.env.params.resolution)
        self.path, self.s_along = prepare_path(path)
        self._idx = 0
        return self._follow(obs), {**info, "path": path}

    def torque(self, action) -> np.ndarray:
        """The torques [N m] for ``action`` (in ``[-1, 1]^4``) in this step: the tracker's plus the bounded
        residual, or the action alone (``"path"``)."""
        a = np.asarray(action, dtype=np.float64).reshape(ACTION_DIM)
        if not np.isfinite(a).all():
            raise ValueError(f"the action must be finite, got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        lim = self.tracker.torque_limit
        if self.mode == "path":
            return lim * a
        return np.clip(self.pursuit.torque + self.bound * a, -lim, lim)

    def step(self, action):
        if self.pursuit is None:
            raise RuntimeError("call reset() before step()")
        tq = self.torque(action)
        obs, reward, terminated, truncated, info = self.env.step(tq)
        info = {**info, "torque": tq, "tracker_torque": self.pursuit.torque}
        if terminated or truncated:
            return np.concatenate([obs, np.zeros(PATH_DIM)]).astype(np.float32), reward, terminated, truncated, info
        return self._follow(obs), reward, terminated, truncated, info

    def render(self):
        return self.env.render()
