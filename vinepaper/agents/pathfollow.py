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

One robot's following (:class:`Follower`: its path, its place on it, the tracker's step) and the action's torque
(:func:`compose`) are the core; three shells use them: :class:`PathFollowEnv` (gymnasium, one robot),
:class:`PathVecEnv` (SB3, the batched env training uses) and :class:`PathPolicy` (the policy as every evaluation's
episode loop drives it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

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


def observation_space(inner: spaces.Box | None = None) -> spaces.Box:
    """The MDP's observation space (``inner``, default the paper's 407 values) and :data:`PATH_DIM` unbounded
    path features after it."""
    if inner is None:
        from vinepaper.sim.env import observation_space as mdp_space

        inner = mdp_space()
    big = np.full(PATH_DIM, np.inf, dtype=np.float32)
    return spaces.Box(np.concatenate([inner.low, -big]), np.concatenate([inner.high, big]), dtype=np.float32)


def action_space() -> spaces.Box:
    """A path-conditioned agent's action: four values in [-1, 1] (:func:`compose` makes them torques)."""
    return spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)


def check_mode(mode: str, bound: float) -> None:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")
    if not (isinstance(bound, int | float) and math.isfinite(bound) and bound > 0):
        raise ValueError(f"the residual's bound must be a positive torque in N m, got {bound!r}")


def compose(mode: str, bound: float, tracker_torque, action, limit: float) -> np.ndarray:
    """The torques [N m] for ``action`` (``(..., 4)`` in ``[-1, 1]``, clipped there): ``"residual"``: the tracker's
    ``tracker_torque`` plus ``bound x action``, clipped to ``+-limit``; ``"path"``: ``limit x action``.

    :raises ValueError: a non-finite action."""
    a = np.asarray(action, dtype=np.float64)
    if not np.isfinite(a).all():
        raise ValueError(f"the action must be finite, got {a.tolist()}")
    a = np.clip(a, -1.0, 1.0)
    if mode == "path":
        return limit * a
    return np.clip(np.asarray(tracker_torque, dtype=np.float64) + bound * a, -limit, limit)


@dataclass
class Follower:
    """One robot following weighted A*'s path of its leg: the path resampled for the tracker, its arc length, the
    closest point reached (``idx``; ``prev_idx`` before the last :meth:`step`) and the tracker's last step."""

    path: np.ndarray
    s_along: np.ndarray
    idx: int = 0
    prev_idx: int = 0
    pursuit: Pursuit | None = None

    @classmethod
    def plan(cls, grid, start_m, goal_m, resolution: float) -> Follower:
        """A follower of weighted A*'s path from ``start_m`` to ``goal_m`` (:func:`plan_path`)."""
        return cls(*prepare_path(plan_path(grid, start_m, goal_m, resolution)))

    def step(self, robot_state, grid, tracker: TrackerParams, robot_params) -> np.ndarray:
        """The tracker's step from ``robot_state`` (kept in :attr:`pursuit`) and the :data:`PATH_DIM` features."""
        self.prev_idx = self.idx
        self.pursuit = pursuit_step(robot_state, self.path, self.s_along, self.idx, grid=grid, params=tracker,
                                    robot_params=robot_params)
        self.idx = self.pursuit.idx
        return path_features(robot_state, self.path, self.s_along, self.pursuit, torque_limit=tracker.torque_limit,
                             lookahead=tracker.lookahead)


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
        check_mode(mode, bound)
        self.env, self.mode, self.bound = env, mode, float(bound)
        self.tracker = tracker or TrackerParams(torque_limit=env.params.action_limit)
        self.observation_space = observation_space(env.observation_space)
        self.action_space = action_space()
        self.render_mode = env.render_mode
        self.follower: Follower | None = None

    @property
    def grid(self):
        return self.env.task.segments[int(self.env.state.map_id[0])].map.grid

    @property
    def pursuit(self) -> Pursuit | None:
        return None if self.follower is None else self.follower.pursuit

    def _observe(self, obs) -> np.ndarray:
        feats = self.follower.step(self.env.state.robot[0], self.grid, self.tracker, self.env.params.robot)
        return np.concatenate([obs, feats]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.env.reset(seed=seed, options=options)
        s = self.env.state
        path = plan_path(self.grid, s.robot[0, :2], s.goal[0], self.env.params.resolution)
        self.follower = Follower(*prepare_path(path))
        return self._observe(obs), {**info, "path": path}

    def torque(self, action) -> np.ndarray:
        """The torques [N m] for ``action`` (in ``[-1, 1]^4``) in this step (:func:`compose`)."""
        a = np.asarray(action, dtype=np.float64).reshape(ACTION_DIM)
        return compose(self.mode, self.bound, self.pursuit.torque, a, self.tracker.torque_limit)

    def step(self, action):
        if self.follower is None:
            raise RuntimeError("call reset() before step()")
        tq = self.torque(action)
        obs, reward, terminated, truncated, info = self.env.step(tq)
        info = {**info, "torque": tq, "tracker_torque": self.pursuit.torque}
        if terminated or truncated:
            return np.concatenate([obs, np.zeros(PATH_DIM)]).astype(np.float32), reward, terminated, truncated, info
        return self._observe(obs), reward, terminated, truncated, info

    def render(self):
        return self.env.render()


class PathVecEnv(VecEnvWrapper):
    """N robots of a :class:`vinepaper.agents.vecenv.VineyardVecEnv` (the paper's MDP, batched) with the
    path-conditioned observation and action: the SB3 env a path-conditioned agent trains in. Each robot's path is
    planned at each of its resets; a final observation (``infos[i]["terminal_observation"]``) carries zeros for
    the path features, as :class:`PathFollowEnv`'s does.

    :param venv: the ``VineyardVecEnv``; :param mode, bound, tracker: as for :class:`PathFollowEnv`.
    """

    def __init__(self, venv, mode: str = "residual", *, bound: float = 3.0, tracker: TrackerParams | None = None):
        check_mode(mode, bound)
        super().__init__(venv, observation_space(venv.observation_space), action_space())
        self.mode, self.bound = mode, float(bound)
        self.tracker = tracker or TrackerParams(torque_limit=venv.params.action_limit)
        self.followers: list[Follower] = []

    def _plan(self, i: int) -> None:
        s = self.venv.state
        self.followers[i] = Follower.plan(self.venv.task.maps.grid(int(s.map_id[i])), s.robot[i, :2], s.goal[i],
                                          self.venv.params.resolution)

    def _observe(self, obs) -> np.ndarray:
        s, maps, rp = self.venv.state, self.venv.task.maps, self.venv.params.robot
        feats = np.stack([f.step(s.robot[i], maps.grid(int(s.map_id[i])), self.tracker, rp)
                          for i, f in enumerate(self.followers)])
        return np.concatenate([obs, feats], axis=1).astype(np.float32)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.followers = [None] * self.num_envs
        for i in range(self.num_envs):
            self._plan(i)
        return self._observe(obs)

    def step_async(self, actions) -> None:
        if not self.followers:
            raise RuntimeError("call reset() before step()")
        base = np.stack([f.pursuit.torque for f in self.followers])
        self.venv.step_async(compose(self.mode, self.bound, base, np.asarray(actions).reshape(self.num_envs, -1),
                                     self.tracker.torque_limit))

    def step_wait(self):
        obs, reward, done, infos = self.venv.step_wait()
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = np.concatenate([infos[i]["terminal_observation"],
                                                               np.zeros(PATH_DIM, dtype=np.float32)])
            self._plan(i)
        return self._observe(obs), reward, done, infos

    # -- exact resume: the MDP's runtime and each robot's path and place on it
    def get_runtime(self) -> dict:
        return {"inner": self.venv.get_runtime(),
                "followers": [{"path": f.path, "s_along": f.s_along, "prev_idx": f.prev_idx} for f in self.followers]}

    def set_runtime(self, data: dict) -> None:
        if not isinstance(data, dict) or not {"inner", "followers"} <= set(data):
            raise ValueError("not a PathVecEnv runtime record (get_runtime() writes one)")
        self.venv.set_runtime(data["inner"])
        self.followers = [Follower(np.array(f["path"]), np.array(f["s_along"]), int(f["prev_idx"]))
                          for f in data["followers"]]
        if self.followers:  # the tracker's step at the current state, as it was taken before the checkpoint
            s, maps, rp = self.venv.state, self.venv.task.maps, self.venv.params.robot
            for i, f in enumerate(self.followers):
                f.step(s.robot[i], maps.grid(int(s.map_id[i])), self.tracker, rp)


class PathPolicy:
    """A path-conditioned agent's policy as the episode loop (:func:`vinepaper.experiments.evaluation.drive`)
    drives it: before each step the loop shows it the robots' states (:meth:`observe_state`); it plans weighted
    A*'s path of each robot's leg when the robot starts it (``episode_start``) or its goal changes, adds the path
    features to the observation, and returns the torques [N m] of ``policy``'s action (:func:`compose`).

    :param policy: anything with SB3's ``predict`` taking the :func:`observation_space` (a trained path agent, or
        its policy file read by :func:`vinepaper.agents.load_policy`, which returns one of these).
    :param mode, bound: as for :class:`PathFollowEnv`.
    """

    def __init__(self, policy, mode: str, bound: float = 3.0):
        check_mode(mode, bound)
        self.policy, self.mode, self.bound = policy, mode, float(bound)
        self.followers: list[Follower | None] = []
        self._goals: np.ndarray | None = None
        self._seen = None

    def observe_state(self, state, maps, params, active=None) -> None:
        """The robots' :class:`vinepaper.sim.mdp.NavState` on ``maps`` before the next :meth:`predict` (every robot
        is computed, ``active`` or not: one batched call of its policy)."""
        self._seen = (state, maps, params)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        if self._seen is None:
            raise RuntimeError("a path-conditioned policy needs the robots' states: drive it with "
                               "vinepaper.experiments.evaluation.drive, which calls observe_state() before each step")
        nav, maps, params = self._seen
        obs = np.asarray(observation, dtype=np.float32).reshape(len(nav), -1)
        n = len(obs)
        starts = np.ones(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        if len(self.followers) != n:
            self.followers, self._goals, starts = [None] * n, np.full((n, 2), np.nan), np.ones(n, bool)
        tracker = TrackerParams(torque_limit=params.action_limit)
        feats = np.empty((n, PATH_DIM))
        for i in range(n):
            grid = maps.grid(int(nav.map_id[i]))
            if starts[i] or not np.array_equal(self._goals[i], nav.goal[i]):
                self.followers[i] = Follower.plan(grid, nav.robot[i, :2], nav.goal[i], params.resolution)
                self._goals[i] = nav.goal[i]
            feats[i] = self.followers[i].step(nav.robot[i], grid, tracker, params.robot)
        action, _ = self.policy.predict(np.concatenate([obs, feats], axis=1).astype(np.float32),
                                        deterministic=deterministic)
        base = np.stack([f.pursuit.torque for f in self.followers])
        return compose(self.mode, self.bound, base, np.asarray(action).reshape(n, ACTION_DIM),
                       params.action_limit), state
