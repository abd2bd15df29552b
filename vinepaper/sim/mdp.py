r"""The navigation MDP (paper Sec. 3.2) as batched pure functions of (state, action, params).

One implementation: the gymnasium ``Env`` and the SB3 ``VecEnv`` in :mod:`vinepaper.sim.env` are thin stateful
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

Beyond the paper (its future work; off unless ``RewardParams.lookahead_weight > 0``, docs/model.md#look-ahead-
safe-speed): ``R -= r_ahead``, ``r_ahead = w_a |v| T_ahead``, with ``T_ahead`` the mean impassability of K points
spaced evenly over the look-ahead distance L along the direction of travel (:func:`lookahead_impassability`).

Episode end (reasons, in priority order when several hold): ``non_finite``, ``off_map`` (the robot's cell
leaves its segment), ``collision`` (at least 5 hitbox cells exactly 1.0), ``goal``, ``entrapment`` (after 100
steps, less than 0.2 m net displacement over the last 50), ``step_limit`` (a failure with -500 as in the paper,
or with ``step_limit_is_failure=False`` a plain truncation without penalty).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from vinepaper.sim import _kernels
from vinepaper.sim import robot as robot_model
from vinepaper.sim.layout import (  # noqa: F401  (re-exported: the MDP's names)
    ACTION_DIM,
    ACTION_LIMIT,
    COLLISION,
    COLLISION_CELLS,
    ENTRAPMENT,
    GOAL,
    NON_FINITE,
    NONE,
    OBS_DIM,
    OBS_KIN,
    OFF_MAP,
    REASONS,
    RESOLUTION,
    REWARD_TERMS,
    STEP_LIMIT,
    STEP_TERMS,
)
from vinepaper.sim.robot import RobotParams
from vinepaper.sim.terrain import MapStack

#: Cap of the observed goal-distance ratio d / d0 (reached only when d0 is tiny; keeps the space bounded).
DISTANCE_RATIO_MAX = 1.0e4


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
    # The look-ahead safe-speed term (beyond the paper: its future work; docs/model.md#look-ahead-safe-speed):
    # r_ahead = lookahead_weight |v| T_ahead, T_ahead the mean impassability over lookahead_distance ahead. 0: off
    lookahead_weight: float = 0.0  # [s/m]
    lookahead_distance: float = 2.0  # [m] L, along the direction of travel (the heading, reversed when v < 0)
    lookahead_points: int = 10  # K points at L/K, 2L/K, ..., L (every 0.2 m by default: two map cells)

    def __post_init__(self) -> None:
        from vinepaper.config import check_fields

        check_fields(self)
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise ValueError(f"RewardParams.{name} must be a finite number, got {value!r}")
        if isinstance(self.lookahead_points, bool) or not isinstance(self.lookahead_points, int) \
                or not 1 <= self.lookahead_points <= 100:
            raise ValueError(f"RewardParams.lookahead_points must be a whole number in 1..100, "
                             f"got {self.lookahead_points!r}")
        if not 0 < self.lookahead_distance <= 2.0:
            raise ValueError(f"RewardParams.lookahead_distance is in m along the heading, within the map's 2 m of "
                             f"padding: 0 < L <= 2, got {self.lookahead_distance!r}")
        for name in ("goal_radius", "v_safe_max", "progress_gate"):
            if getattr(self, name) <= 0:
                raise ValueError(f"RewardParams.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("goal_reward", "failure_penalty", "progress_weight", "heading_weight", "speed_weight",
                     "lookahead_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"RewardParams.{name} is a magnitude (its sign is in eqs. 8-13): must be >= 0, "
                                 f"got {getattr(self, name)!r}")


@dataclass(frozen=True)
class MDPParams:
    """Everything that defines the MDP besides the maps and routes."""

    reward: RewardParams = field(default_factory=RewardParams)
    robot: RobotParams = field(default_factory=RobotParams)
    dt: float = robot_model.DT  # [s] control step (Sec. 3.1)
    action_limit: float = ACTION_LIMIT  # [N m] motor torque limit (eq. 7)
    max_steps: int = 1000  # [steps] episode step limit (docs/model.md#episode-end: the authors' runs use 200-1000)
    step_limit_is_failure: bool = True  # the paper: the step limit is a failure with -500
    entrapment_after: int = 100  # [steps] entrapment is checked from this step on
    entrapment_window: int = 50  # [steps] over which the net displacement is measured
    entrapment_distance: float = 0.2  # [m]
    collision_cells: int = COLLISION_CELLS  # hitbox cells at 1.0 that count as a collision
    v_norm: float = 5.0  # [m/s] observation scale of v (eq. 5)
    omega_norm: float = 5.0  # [rad/s] observation scale of omega (eq. 5)
    resolution: float = RESOLUTION  # [m] per map cell

    def __post_init__(self) -> None:
        from vinepaper.config import check_fields

        check_fields(self)
        for name in ("max_steps", "entrapment_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"MDPParams.{name} must be >= 1, got {getattr(self, name)!r}")
        from vinepaper.limits import MAX_WINDOW_STEPS, check_at_most

        check_at_most("MDPParams.entrapment_window", self.entrapment_window, MAX_WINDOW_STEPS,
                      "steps of position history per robot; five times the longest episode")
        if self.entrapment_after < 0:
            raise ValueError(f"MDPParams.entrapment_after must be >= 0, got {self.entrapment_after!r}")
        if not 1 <= self.collision_cells <= 25:
            raise ValueError(f"MDPParams.collision_cells counts cells of the 5 x 5 hitbox: 1..25, "
                             f"got {self.collision_cells!r}")
        for name in ("dt", "action_limit", "v_norm", "omega_norm", "resolution"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"MDPParams.{name} must be a positive finite number, got {value!r}")
        if self.dt > 1.0:
            raise ValueError(f"MDPParams.dt is the control step in s (the paper's 0.05): {self.dt!r} is not one")
        if not (math.isfinite(self.entrapment_distance) and self.entrapment_distance >= 0):
            raise ValueError(f"MDPParams.entrapment_distance must be a finite distance >= 0 m, "
                             f"got {self.entrapment_distance!r}")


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
    if len(goal) != n or np.size(map_id) not in (1, n) or np.size(theta) not in (1, n):
        raise ValueError(f"reset_state: {n} starts but {len(goal)} goals, {np.size(map_id)} map ids and "
                         f"{np.size(theta)} headings (give one each, or one map id / heading for all)")
    for what, arr in (("start", start), ("goal", goal), ("theta", np.asarray(theta, dtype=np.float64))):
        if not np.isfinite(arr).all():
            raise ValueError(f"reset_state: {what} must be finite, got {arr.tolist()!r:.80}")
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


@lru_cache(maxsize=64)
def _vectors(params: MDPParams) -> tuple[np.ndarray, np.ndarray]:
    return _kernels.robot_vector(params.robot), _kernels.mdp_vector(params, DISTANCE_RATIO_MAX)


def check_state(state: NavState, maps: MapStack, params: MDPParams) -> None:
    """Raise ``ValueError`` unless ``state`` fits ``maps`` and ``params``: every array of N rows and the right
    shape, each ``map_id`` an index of ``maps``, the history as long as ``params.entrapment_window``.

    The compiled kernels index with these values unchecked, so this is the boundary that keeps them in bounds.
    """
    if not isinstance(params, MDPParams):
        raise TypeError(f"params must be an MDPParams (vinepaper.config.from_dict(MDPParams, {{...}}) builds one from a"
                        f" dict), got {type(params).__name__}")
    n = len(state.robot)
    want = {"robot": (n, 7), "map_id": (n,), "goal": (n, 2), "d0": (n,), "d_prev": (n,), "t": (n,),
            "history": (n, params.entrapment_window, 2)}
    for name, shape in want.items():
        got = np.shape(getattr(state, name))
        if got != shape:
            hint = (f"; the state was built with entrapment_window {got[1]} but params has "
                    f"{params.entrapment_window}: build it with reset_state(..., params)") if name == "history" \
                and len(got) == 3 else ""
            raise ValueError(f"state.{name} has shape {got}, expected {shape}{hint}")
    for name in ("goal", "d0"):  # (a non-finite robot state is an episode end, NON_FINITE, not an error)
        arr = getattr(state, name)
        if not np.isfinite(arr).all():
            bad = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ValueError(f"state.{name} of robot {bad} is not finite ({arr[bad]!r}): set a finite goal")
    ids = state.map_id
    if ids.dtype.kind not in "iu":
        raise ValueError(f"state.map_id must be integers, got dtype {ids.dtype}")
    if n and (ids.min() < 0 or ids.max() >= len(maps)):
        bad = int(ids[(ids < 0) | (ids >= len(maps))][0])
        raise ValueError(f"map_id {bad} is out of range: this task has {len(maps)} segment(s), ids 0..{len(maps) - 1}")


def observe(state: NavState, maps: MapStack, params: MDPParams = MDPParams()) -> np.ndarray:
    """``(N, 407)`` float32 observations of ``state`` (eqs. 4-6).

    :raises ValueError: if ``state`` does not fit ``maps`` and ``params`` (:func:`check_state`).
    """
    check_state(state, maps, params)
    obs = np.empty((len(state), OBS_DIM), dtype=np.float32)
    _kernels.observe(state.robot, state.goal, state.d0, state.map_id, maps.stack, maps.shapes, maps.PAD,
                     _vectors(params)[1], obs)
    return obs


@dataclass(frozen=True)
class Transition:
    """What :func:`transition` returns; every array has leading dimension N.

    ``terms`` maps each name of :data:`REWARD_TERMS` (and ``t_diff``, ``v_safe``, ``distance``) to ``(N,)``; with the
    look-ahead term on, also ``r_ahead`` and ``t_ahead`` (:func:`lookahead_impassability`).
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
    try:
        action = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be numbers: ({n}, 4) torques [tau_FL, tau_FR, tau_RL, tau_RR] in N m, "
                         f"got {type(action).__name__}") from None
    if action.shape == (ACTION_DIM,):  # one action for every robot
        action = np.broadcast_to(action, (n, ACTION_DIM))
    elif action.shape != (n, ACTION_DIM):  # a scalar or (1,) would silently drive all four tracks alike
        raise ValueError(
            f"action must have shape ({n}, 4) [tau_FL, tau_FR, tau_RL, tau_RR] in N m, got {action.shape}"
        )
    if not np.isfinite(action).all():
        bad = np.argwhere(~np.isfinite(action))[0]
        raise ValueError(
            f"non-finite action {action[bad[0]].tolist()} for robot {int(bad[0])}: torques must be finite "
            "numbers in N m (they are clipped to [-10, 10]); check the policy's output for NaN"
        )
    return action


#: [N m] The evaluation protocols round every torque to a multiple of this (2^-20 N m, about 1e-6): it absorbs the
#: last-bit differences a float64 policy shows between CPUs, thread counts and batches, so that the same weights give
#: the same rollout everywhere (docs/model.md#exact-evaluation). A power of two, so the rounding itself is exact.
TORQUE_QUANTUM = 2.0**-20


def protocol_action(action, n: int, params: MDPParams) -> np.ndarray:
    """The torques an evaluation protocol applies: ``action`` as ``(n, 4)`` float64 [N m], clipped to
    ``[-action_limit, action_limit]`` (eq. 7) and rounded to :data:`TORQUE_QUANTUM`. Training does not round."""
    lim = params.action_limit
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(n, ACTION_DIM), -lim, lim)
    return np.round(a / TORQUE_QUANTUM) * TORQUE_QUANTUM


def transition(state: NavState, action, maps: MapStack, params: MDPParams = MDPParams(), *,
               inplace: bool = False) -> Transition:
    """One control step of every robot: dynamics, observation, reward terms and episode end.

    :param state: the current :class:`NavState` of N robots (not modified unless ``inplace``).
    :param action: ``(N, 4)`` torques [N m]; clipped to ``[-action_limit, action_limit]`` (eq. 7).
    :param maps: the segments the robots' ``map_id`` index.
    :param inplace: update ``state.history`` in place instead of copying it (for shells that own their state
        and never look back at it; the result is the same).
    :raises ValueError: on a non-finite action, or a state that does not fit ``maps`` and ``params``.
    """
    n = len(state)
    check_state(state, maps, params)
    action = np.ascontiguousarray(check_action(action, n))
    history = state.history if inplace else state.history.copy()
    new_robot = np.empty((n, 7))
    new_t = np.empty(n, dtype=np.int64)
    distance = np.empty(n)
    obs = np.empty((n, OBS_DIM), dtype=np.float32)
    reward = np.empty(n)
    reason = np.empty(n, dtype=np.int64)
    terms = np.empty((n, len(STEP_TERMS)))
    p, q = _vectors(params)
    _kernels.transition(state.robot, action, state.goal, state.d0, state.d_prev, state.t, history, state.map_id,
                        maps.stack, maps.shapes, maps.PAD, p, q,
                        new_robot, new_t, distance, obs, reward, reason, terms)
    truncated = reason == STEP_LIMIT if not params.step_limit_is_failure else np.zeros(n, dtype=bool)
    terminated = (reason != NONE) & ~truncated
    new = NavState(new_robot, state.map_id, state.goal, state.d0, distance, new_t, history)
    named = {k: terms[:, c] for c, k in enumerate(STEP_TERMS)}
    rp = params.reward
    if rp.lookahead_weight > 0:
        t_ahead = lookahead_impassability(new_robot, state.map_id, maps, rp.lookahead_distance,
                                          rp.lookahead_points, params.resolution)
        r_ahead = np.where(reason == NON_FINITE, 0.0, rp.lookahead_weight * np.abs(new_robot[:, 3]) * t_ahead)
        reward -= r_ahead
        named.update(r_ahead=r_ahead, t_ahead=t_ahead)
    return Transition(new, obs, reward, terminated, truncated, reason, named)


def lookahead_impassability(robot: np.ndarray, map_id: np.ndarray, maps: MapStack, distance: float, points: int,
                            resolution: float = RESOLUTION) -> np.ndarray:
    """``T_ahead`` ``(N,)``: the mean impassability of the cells under ``points`` points at ``distance * k /
    points`` (k = 1..points) [m] from each robot along its direction of travel (its heading; the heading reversed
    when ``v < 0``), each point at its nearest cell as the hitbox's (``floor(x / res + 0.5)``). Points off the
    segment read its padding, 1.0 (leaving the map is impassable); ``distance`` is at most the padding's 2 m."""
    x, y, th, v = robot[:, 0], robot[:, 1], robot[:, 2], robot[:, 3]
    heading = np.where(v < 0, th + math.pi, th)
    s = distance * np.arange(1, points + 1) / points
    px = x[:, None] + s[None, :] * np.cos(heading)[:, None]
    py = y[:, None] + s[None, :] * np.sin(heading)[:, None]
    pad, (_, h, w) = maps.PAD, maps.stack.shape
    row = np.clip(np.floor(np.nan_to_num(px) / resolution + 0.5).astype(np.int64) + pad, 0, h - 1)
    col = np.clip(np.floor(np.nan_to_num(py) / resolution + 0.5).astype(np.int64) + pad, 0, w - 1)
    return maps.stack[map_id[:, None], row, col].mean(axis=1, dtype=np.float64)
