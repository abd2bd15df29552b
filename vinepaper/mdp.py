r"""The navigation MDP (paper Sec. 3.2) as batched pure functions of (state, action, params).

One implementation: the gymnasium ``Env`` and the SB3 ``VecEnv`` in :mod:`vinepaper.env` are thin stateful
shells over :func:`reset_state`, :func:`observe` and :func:`transition`.

Observation (eqs. 4-6), 407 float32 values::

    o = [sin th, cos th, sin e, cos e, d / d0, v / 5, omega / 5, vec(M)]

with the heading error ``e = wrap(atan2(dy, dx) - th)`` to the active goal, ``d0`` the distance from where
that goal became active, and ``M`` the 20 x 20 local window (row-major).

Reward (eqs. 8-13)::

    R = r_fin + r_progress + r_heading - r_speed
    r_progress = 100 (d_prev - d)            if v < 3 m/s, else 0
    r_heading  = 1 - 6 (e / pi)^2
    r_speed    = 5 (|v| - v_safe)^2          if |v| > v_safe, v_safe = 2 (1 - T_diff), T_diff = mean(hitbox)
    r_fin      = +100 on reaching the goal (d < 0.3 m); -500 on collision, leaving the map, entrapment,
                 a non-finite state, or the step limit

Episode end (reasons, in priority order when several hold): ``non_finite``, ``off_map`` (the robot's cell
leaves its segment), ``collision`` (at least 5 hitbox cells exactly 1.0), ``goal``, ``entrapment`` (after 100
steps, less than 0.2 m net displacement over the last 50), ``step_limit`` (a failure with -500 as in the paper,
or with ``step_limit_is_failure=False`` a plain truncation without penalty).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import robot as robot_model
from .robot import RobotParams
from .terrain import HITBOX, RESOLUTION, WINDOW, WINDOW_CENTER, MapStack, world_to_cell

#: Cap of the observed goal-distance ratio d / d0 (reached only when d0 is tiny; keeps the space bounded).
DISTANCE_RATIO_MAX = 1.0e4
OBS_KIN = 7  # kinematic/navigation part of the observation (eq. 5)
OBS_DIM = OBS_KIN + WINDOW * WINDOW  # 407 (eq. 6)
ACTION_DIM = 4

#: Episode-end reasons; index 0 means the episode goes on.
REASONS = ("none", "goal", "collision", "off_map", "entrapment", "step_limit", "non_finite")
NONE, GOAL, COLLISION, OFF_MAP, ENTRAPMENT, STEP_LIMIT, NON_FINITE = range(len(REASONS))
#: Names of the reward terms reported in ``info`` (R = r_fin + r_progress + r_heading - r_speed).
REWARD_TERMS = ("r_fin", "r_progress", "r_heading", "r_speed")


@dataclass(frozen=True)
class RewardParams:
    """Weights and thresholds of the reward (eqs. 8-13)."""

    goal_reward: float = 100.0  # [-] r_fin on reaching the goal (eq. 9)
    failure_penalty: float = 500.0  # [-] r_fin = -failure_penalty on failure (eq. 9)
    goal_radius: float = 0.3  # [m] acceptance radius (eq. 9)
    progress_weight: float = 100.0  # [1/m] (eq. 10)
    progress_gate: float = 3.0  # [m/s] progress is credited only while v < gate (eq. 10)
    heading_bias: float = 1.0  # [-] (eq. 11)
    heading_weight: float = 6.0  # [-] (eq. 11)
    speed_weight: float = 5.0  # [s^2/m^2] (eq. 12)
    v_safe_max: float = 2.0  # [m/s] safe speed on free ground (eq. 13)


@dataclass(frozen=True)
class MDPParams:
    """Everything that defines the MDP besides the maps and routes."""

    reward: RewardParams = field(default_factory=RewardParams)
    robot: RobotParams = field(default_factory=RobotParams)
    dt: float = robot_model.DT  # [s] control step (Sec. 3.1)
    action_limit: float = 10.0  # [N m] motor torque limit (eq. 7)
    max_steps: int = 1000  # [steps] episode step limit (facts.md: the code uses 200-1000)
    step_limit_is_failure: bool = True  # the paper: the step limit is a failure with -500
    entrapment_after: int = 100  # [steps] entrapment is checked from this step on
    entrapment_window: int = 50  # [steps] over which the net displacement is measured
    entrapment_distance: float = 0.2  # [m]
    collision_cells: int = 5  # hitbox cells at 1.0 that count as a collision
    v_norm: float = 5.0  # [m/s] observation scale of v (eq. 5)
    omega_norm: float = 5.0  # [rad/s] observation scale of omega (eq. 5)
    resolution: float = RESOLUTION  # [m] per map cell

    def __post_init__(self) -> None:
        if self.max_steps < 1 or self.entrapment_window < 1:
            raise ValueError("max_steps and entrapment_window must be positive")
        if not (self.action_limit > 0 and self.dt > 0):
            raise ValueError("action_limit and dt must be positive")


@dataclass(frozen=True)
class NavState:
    """The batched MDP state of N robots (all arrays have leading dimension N).

    :param robot: ``(N, 7)`` robot states.
    :param map_id: ``(N,)`` index of each robot's segment in the :class:`MapStack`.
    :param goal: ``(N, 2)`` [m] active goal.
    :param d0: ``(N,)`` [m] distance from where the goal became active to the goal.
    :param d_prev: ``(N,)`` [m] goal distance at the previous step.
    :param t: ``(N,)`` steps taken in the episode.
    :param history: ``(N, W, 2)`` [m] ring buffer of the last ``entrapment_window`` positions.
    """

    robot: np.ndarray
    map_id: np.ndarray
    goal: np.ndarray
    d0: np.ndarray
    d_prev: np.ndarray
    t: np.ndarray
    history: np.ndarray

    def __len__(self) -> int:
        return len(self.robot)


def reset_state(map_id, start, goal, theta, params: MDPParams = MDPParams()) -> NavState:
    """Fresh episodes: robots at ``start`` ``(N, 2)`` [m] facing ``theta`` ``(N,)``, at rest, z = z' = 0."""
    start = np.asarray(start, dtype=np.float64).reshape(-1, 2)
    goal = np.asarray(goal, dtype=np.float64).reshape(-1, 2)
    n = len(start)
    theta = np.broadcast_to(np.asarray(theta, dtype=np.float64), (n,))
    state = robot_model.initial_state(start[:, 0], start[:, 1], theta)
    d0 = np.hypot(goal[:, 0] - start[:, 0], goal[:, 1] - start[:, 1])
    history = np.repeat(start[:, None, :], params.entrapment_window, axis=1)
    return NavState(state, np.broadcast_to(np.asarray(map_id, dtype=np.int64), (n,)).copy(), goal.copy(),
                    d0, d0.copy(), np.zeros(n, dtype=np.int64), history)


def set_goal(state: NavState, goal, mask=None) -> NavState:
    """Make ``goal`` ``(N, 2)`` the active goal where ``mask``; ``d0`` restarts from the current position.

    Used for multi-waypoint routes (the test protocol).
    """
    n = len(state)
    mask = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
    goal = np.broadcast_to(np.asarray(goal, dtype=np.float64), (n, 2))
    new_goal = np.where(mask[:, None], goal, state.goal)
    d = np.hypot(new_goal[:, 0] - state.robot[:, 0], new_goal[:, 1] - state.robot[:, 1])
    return replace(state, goal=new_goal, d0=np.where(mask, d, state.d0), d_prev=np.where(mask, d, state.d_prev))


def assign(state: NavState, idx, rows: NavState) -> None:
    """Overwrite rows ``idx`` of ``state`` with ``rows`` in place (for shells that own ``state``)."""
    for name in NavState.__dataclass_fields__:
        getattr(state, name)[idx] = getattr(rows, name)


def merge(old: NavState, new: NavState, mask) -> NavState:
    """Rows of ``new`` where ``mask`` (``(N,)`` bool), else rows of ``old`` (new arrays; inputs unchanged)."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return old
    out = {}
    for name in NavState.__dataclass_fields__:
        a, b = getattr(old, name), getattr(new, name)
        m = mask.reshape((-1,) + (1,) * (a.ndim - 1))
        out[name] = np.where(m, b, a)
    return NavState(**out)


def _heading_error(state: NavState) -> np.ndarray:
    x, y, th = state.robot[:, 0], state.robot[:, 1], state.robot[:, 2]
    e = np.arctan2(state.goal[:, 1] - y, state.goal[:, 0] - x) - th
    return np.mod(e + np.pi, 2.0 * np.pi) - np.pi


def _observation(state: NavState, window: np.ndarray, distance: np.ndarray, e: np.ndarray,
                 params: MDPParams) -> np.ndarray:
    n = len(state)
    obs = np.empty((n, OBS_DIM), dtype=np.float32)
    th = state.robot[:, 2]
    obs[:, 0] = np.sin(th)
    obs[:, 1] = np.cos(th)
    obs[:, 2] = np.sin(e)
    obs[:, 3] = np.cos(e)
    obs[:, 4] = np.minimum(distance / np.maximum(state.d0, 1e-9), DISTANCE_RATIO_MAX)
    obs[:, 5] = state.robot[:, 3] / params.v_norm
    obs[:, 6] = state.robot[:, 4] / params.omega_norm
    obs[:, OBS_KIN:] = window.reshape(n, WINDOW * WINDOW)
    return obs


def _windows(state: NavState, maps: MapStack, params: MDPParams):
    row, col = world_to_cell(state.robot[:, 0], state.robot[:, 1], params.resolution)
    return row, col, maps.cell_windows(state.map_id, row, col)


def observe(state: NavState, maps: MapStack, params: MDPParams = MDPParams()) -> np.ndarray:
    """``(N, 407)`` float32 observations of ``state`` (eqs. 4-6)."""
    _, _, window = _windows(state, maps, params)
    distance = np.hypot(state.goal[:, 0] - state.robot[:, 0], state.goal[:, 1] - state.robot[:, 1])
    return _observation(state, window, distance, _heading_error(state), params)


@dataclass(frozen=True)
class Transition:
    """What :func:`transition` returns; every array has leading dimension N.

    ``terms`` maps each name of :data:`REWARD_TERMS` (and ``t_diff``, ``v_safe``, ``distance``) to ``(N,)``.
    ``reason`` indexes :data:`REASONS`.
    """

    state: NavState
    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    reason: np.ndarray
    terms: dict


def check_action(action, n: int) -> np.ndarray:
    """``(N, 4)`` float64 torques from ``action``; a non-finite value raises ``ValueError``."""
    action = np.asarray(action, dtype=np.float64)
    if action.shape != (n, ACTION_DIM):
        try:
            action = np.broadcast_to(action, (n, ACTION_DIM))
        except ValueError:
            raise ValueError(
                f"action must have shape ({n}, 4) [tau_FL, tau_FR, tau_RL, tau_RR] in N m, got {action.shape}"
            ) from None
    if not np.isfinite(action).all():
        bad = np.argwhere(~np.isfinite(action))[0]
        raise ValueError(
            f"non-finite action {action[bad[0]].tolist()} for robot {int(bad[0])}: torques must be finite "
            "numbers in N m (they are clipped to [-10, 10]); check the policy's output for NaN"
        )
    return action


def transition(state: NavState, action, maps: MapStack, params: MDPParams = MDPParams(), *,
               inplace: bool = False) -> Transition:
    """One control step of every robot: dynamics, observation, reward terms and episode end.

    :param state: the current :class:`NavState` of N robots (not modified unless ``inplace``).
    :param action: ``(N, 4)`` torques [N m]; clipped to ``[-action_limit, action_limit]`` (eq. 7).
    :param maps: the segments the robots' ``map_id`` index.
    :param inplace: update ``state.history`` in place instead of copying it (for shells that own their state
        and never look back at it; the result is the same).
    :raises ValueError: on a non-finite action.
    """
    n = len(state)
    rp = params.reward
    lim = params.action_limit
    torque = np.minimum(np.maximum(check_action(action, n), -lim), lim)
    new_robot = robot_model.step(state.robot, torque, params.robot, params.dt)
    t = state.t + 1
    x, y = new_robot[:, 0], new_robot[:, 1]
    v = new_robot[:, 3]

    finite = np.isfinite(new_robot).all(axis=1)
    if not finite.all():  # keep the arithmetic below finite; the episode ends with reason non_finite
        new_robot = np.where(finite[:, None], new_robot, np.nan_to_num(new_robot, nan=0.0, posinf=0.0, neginf=0.0))
        x, y, v = new_robot[:, 0], new_robot[:, 1], new_robot[:, 3]

    # ring buffer of positions for the entrapment test: slot t % W holds the position W steps ago
    slot = t % params.entrapment_window
    rows = np.arange(n)
    past = state.history[rows, slot]
    history = state.history if inplace else state.history.copy()
    history[rows, slot, 0] = x
    history[rows, slot, 1] = y

    row, col = world_to_cell(x, y, params.resolution)
    window = maps.cell_windows(state.map_id, row, col)
    lo = WINDOW_CENTER - HITBOX // 2
    hit = window[:, lo : lo + HITBOX, lo : lo + HITBOX]
    t_diff = hit.sum(axis=(1, 2), dtype=np.float64) / (HITBOX * HITBOX)
    n_ones = (hit >= 1.0).sum(axis=(1, 2))

    dx, dy = state.goal[:, 0] - x, state.goal[:, 1] - y
    distance = np.hypot(dx, dy)
    e = np.arctan2(dy, dx) - new_robot[:, 2]
    e = np.mod(e + np.pi, 2.0 * np.pi) - np.pi

    r_progress = np.where(v < rp.progress_gate, rp.progress_weight * (state.d_prev - distance), 0.0)
    e_h = e / np.pi
    r_heading = rp.heading_bias - rp.heading_weight * e_h * e_h
    v_safe = rp.v_safe_max * (1.0 - t_diff)
    excess = np.maximum(np.abs(v) - v_safe, 0.0)
    r_speed = rp.speed_weight * excess * excess

    reason = np.zeros(n, dtype=np.int64)
    at_limit = t >= params.max_steps
    trapped = (t >= params.entrapment_after) & (np.hypot(x - past[:, 0], y - past[:, 1]) < params.entrapment_distance)
    # assign in reverse priority so that the highest-priority reason wins
    reason[at_limit] = STEP_LIMIT
    reason[trapped] = ENTRAPMENT
    reason[distance < rp.goal_radius] = GOAL
    reason[n_ones >= params.collision_cells] = COLLISION
    reason[~maps.on_map(state.map_id, row, col)] = OFF_MAP
    reason[~finite] = NON_FINITE

    truncated = (reason == STEP_LIMIT) & (not params.step_limit_is_failure)
    failure = (reason != NONE) & (reason != GOAL) & ~truncated
    r_fin = np.where(reason == GOAL, rp.goal_reward, 0.0) - np.where(failure, rp.failure_penalty, 0.0)
    if not finite.all():
        r_progress = np.where(finite, r_progress, 0.0)
        r_heading = np.where(finite, r_heading, 0.0)
        r_speed = np.where(finite, r_speed, 0.0)
    reward = r_fin + r_progress + r_heading - r_speed
    terminated = (reason != NONE) & ~truncated

    new = NavState(new_robot, state.map_id, state.goal, state.d0, distance, t, history)
    obs = _observation(new, window, distance, e, params)
    terms = {"r_fin": r_fin, "r_progress": r_progress, "r_heading": r_heading, "r_speed": r_speed,
             "t_diff": t_diff, "v_safe": v_safe, "distance": distance}
    return Transition(new, obs, reward, terminated, truncated, reason, terms)


# --------------------------------------------------------------------------------------------------------
# Tasks: which segments and routes episodes are drawn from
# --------------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Task:
    """Segments and their routes; resets choose a segment uniformly, then one of its routes uniformly,
    swap start and goal with probability 0.5 and draw the heading uniformly in [-pi, pi) (facts.md).

    :param name: e.g. ``"paper-training"`` or ``"synthetic(seed=0)"``.
    :param segments: :class:`vinepaper.scenarios.Segment` objects.
    """

    name: str
    segments: tuple

    def __post_init__(self) -> None:
        if not self.segments or any(len(s.routes) == 0 for s in self.segments):
            raise ValueError(f"task {self.name!r}: every segment needs at least one route")
        object.__setattr__(self, "maps", MapStack([s.map for s in self.segments]))

    def sample(self, rng: np.random.Generator, resolution: float = RESOLUTION):
        """One reset draw from ``rng``: ``(map_id, start_xy, goal_xy, theta)``.

        One call ``rng.random(4)`` gives the segment, the route, the swap and the heading, so a reset costs
        one generator call (resets of many robots stay cheap).
        """
        u = rng.random(4)
        k = min(int(u[0] * len(self.segments)), len(self.segments) - 1)
        routes = self.segments[k].routes
        a, b = routes[min(int(u[1] * len(routes)), len(routes) - 1)]
        if u[2] < 0.5:
            a, b = b, a
        theta = -math.pi + 2.0 * math.pi * float(u[3])
        return k, a * resolution, b * resolution, theta
