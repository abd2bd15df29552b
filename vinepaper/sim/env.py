"""The gymnasium shell over the pure MDP functions of :mod:`vinepaper.sim.mdp`, and what every shell shares.

* :class:`VineyardNavEnv` — one robot, registered as ``vinepaper/VineyardNav-v0``.
* :func:`make_task`, :func:`observation_space`, :func:`action_space` — also used by the batched SB3 shell,
  :class:`vinepaper.agents.vecenv.VineyardVecEnv` (N robots stepped by one numpy call), which lives with the
  agents because SB3's ``VecEnv`` brings torch with it.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vinepaper.sim import mdp
from vinepaper.sim.mdp import OBS_DIM, REASONS, REWARD_TERMS, MDPParams
from vinepaper.sim.tasks import TASK_KINDS, Task, make_task  # noqa: F401  (re-exported)
from vinepaper.sim.terrain import PassabilityMap


def observation_space(params: MDPParams | None = None) -> spaces.Box:
    """The 407-dimensional observation space (eq. 6), with the bounds the dynamics guarantee."""
    params = params or MDPParams()
    rp = params.robot
    low = np.zeros(OBS_DIM, dtype=np.float32)
    high = np.ones(OBS_DIM, dtype=np.float32)
    low[:4] = -1.0  # sin th, cos th, sin e, cos e
    high[4] = mdp.DISTANCE_RATIO_MAX  # d / d0 grows if the robot moves away from the goal (capped)
    low[5], high[5] = -rp.v_max / params.v_norm, rp.v_max / params.v_norm  # the speed cap
    # omega never exceeds its terminal value with all tracks saturated against each other, starting at rest
    w_max = 4.0 * rp.F_max * rp.y_offset / max(rp.b_omega, 1e-9) / params.omega_norm
    low[6], high[6] = -w_max * 1.001, w_max * 1.001
    return spaces.Box(low, high, dtype=np.float32)


def action_space(params: MDPParams) -> spaces.Box:
    lim = params.action_limit
    return spaces.Box(-lim, lim, shape=(4,), dtype=np.float32)


def _info(tr: mdp.Transition, i: int) -> dict[str, Any]:
    terms = {k: float(tr.terms[k][i]) for k in (*REWARD_TERMS, "r_ahead") if k in tr.terms}
    return {
        "rewards": terms,
        "t_diff": float(tr.terms["t_diff"][i]),
        "v_safe": float(tr.terms["v_safe"][i]),
        "distance": float(tr.terms["distance"][i]),
        "end_reason": REASONS[int(tr.reason[i])],
        "is_success": bool(tr.reason[i] == mdp.GOAL),
    }


class VineyardNavEnv(gym.Env):
    """Torque-level navigation of the four-track vineyard robot on a passability map.

    ## Description
    The robot must reach a goal on a segment of a vineyard passability map by commanding its four track
    torques (paper Sec. 3.2). Dynamics: :mod:`vinepaper.sim.robot` (eqs. 1-3, arc integration, dt = 0.05 s).

    ## Action Space
    ``Box(-10, 10, (4,), float32)``

    | index | action | unit |
    |---|---|---|
    | 0-3 | torque of the FL, FR, RL, RR motor, clipped to [-10, 10] (eq. 7) | N m |

    ## Observation Space
    ``Box(407,)`` float32 (eqs. 4-6)

    | index | observation | unit |
    |---|---|---|
    | 0, 1 | sin, cos of the heading theta | - |
    | 2, 3 | sin, cos of the heading error to the goal | - |
    | 4 | goal distance / distance when the goal became active | - |
    | 5 | v / 5 | (m/s) / (m/s) |
    | 6 | omega / 5 | (rad/s) / (rad/s) |
    | 7-406 | 20 x 20 passability window in the global frame, row-major, 1 = impassable | - |

    ## Rewards
    ``R = r_fin + r_progress + r_heading - r_speed`` (eqs. 8-13); each term is in ``info["rewards"]``.

    ## Starting State
    A segment uniformly, one of its routes uniformly, start and goal swapped with probability 0.5, heading
    uniform in [-pi, pi), at rest.

    ## Episode End
    Terminated on reaching the goal (d < 0.3 m, +100), collision, leaving the map, entrapment, a non-finite
    state, or the step limit (-500 each); ``info["end_reason"]`` names it. With
    ``step_limit_is_failure=False`` the step limit truncates without the penalty.

    ## Arguments
    ``gym.make("vinepaper/VineyardNav-v0", map_source="auto", render_mode=None, params=None, **mdp_overrides)``;
    ``map_source`` is ``"auto"``, ``"aerial"``, ``"synthetic"``, a :class:`PassabilityMap` or a :class:`Task`;
    ``mdp_overrides`` are fields of :class:`vinepaper.sim.mdp.MDPParams` (unknown names are rejected).

    ## Version History
    * v0: the paper's MDP.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, map_source: str | PassabilityMap | Task = "auto", *, render_mode: str | None = None,
                 params: MDPParams | dict | None = None, task_seed: int = 0, **overrides) -> None:
        base = mdp_params(params, overrides, render_mode)
        self.params = base
        self.task = make_task(map_source, seed=task_seed)
        self.render_mode = render_mode
        self.observation_space = observation_space(base)
        self.action_space = action_space(base)
        self.state: mdp.NavState | None = None
        self._last_obs: np.ndarray | None = None
        self._ended = False

    #: what ``reset(options=...)`` accepts
    RESET_OPTIONS = ("start", "goal", "map_id", "theta")

    def _reset_options(self, options) -> dict:
        """``options`` checked: a dict of known keys, a segment index in range, finite (2,) points and heading."""
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise TypeError(f"reset options must be a dict (keys {', '.join(self.RESET_OPTIONS)}), "
                            f"got {type(options).__name__}")
        unknown = sorted(set(options) - set(self.RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}: use {', '.join(self.RESET_OPTIONS)}")
        out = dict(options)
        if "map_id" in out:
            k, m = out["map_id"], len(self.task.segments)
            if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= int(k) < m:
                raise ValueError(f"map_id must be an integer in 0..{m - 1} (this task has {m} segment(s)), got {k!r}")
            out["map_id"] = int(k)
        for key in ("start", "goal"):
            if key in out:
                try:
                    p = np.asarray(out[key], dtype=np.float64)
                except (TypeError, ValueError):
                    p = np.array([np.nan])
                if p.shape != (2,) or not np.isfinite(p).all():
                    raise ValueError(f"{key} must be two finite numbers (x, y) in m, got {out[key]!r}")
                out[key] = p
        if "theta" in out:
            try:
                th = float(out["theta"])
            except (TypeError, ValueError):
                th = math.nan
            if not math.isfinite(th):
                raise ValueError(f"theta must be a finite heading in rad, got {out['theta']!r}")
            out["theta"] = th
        return out

    def _check_route(self, k: int, start: np.ndarray, goal: np.ndarray) -> None:
        """A start and goal given in reset options: on segment ``k``, the start not in collision, apart."""
        from vinepaper.sim.scenarios import ScenarioError, check_cell

        seg = self.task.segments[k]
        res = self.params.resolution
        rows, cols = seg.map.grid.shape
        for what, p in (("start", start), ("goal", goal)):
            if not (0 <= p[0] < rows * res and 0 <= p[1] < cols * res):
                raise ValueError(f"{what} {tuple(p)} m lies off segment {seg.name!r} (0..{rows * res:g} x "
                                 f"0..{cols * res:g} m)")
        try:
            check_cell(seg.map.grid, np.floor(start / res + 0.5).astype(int), f"start {tuple(start)} m:")
        except ScenarioError as exc:
            raise ValueError(str(exc)) from None
        if np.hypot(*(goal - start)) <= self.params.reward.goal_radius:
            raise ValueError(f"start {tuple(start)} and goal {tuple(goal)} m are within the goal radius "
                             f"({self.params.reward.goal_radius} m): the episode would end before it begins")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = self._reset_options(options)
        k, start, goal, theta = self.task.sample(self.np_random, self.params.resolution)
        if "start" in options or "goal" in options or "map_id" in options:
            k = options.get("map_id", k)
            start = options.get("start", start)
            goal = options.get("goal", goal)
            theta = options.get("theta", theta)
        elif "theta" in options:
            theta = options["theta"]
        if "start" in options or "goal" in options:
            self._check_route(k, np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64))
        state = mdp.reset_state([k], np.asarray(start, dtype=np.float64)[None],
                                np.asarray(goal, dtype=np.float64)[None], [theta], self.params)
        obs = mdp.observe(state, self.task.maps, self.params)[0]
        self.state, self._last_obs, self._ended = state, obs, False  # only once everything has succeeded
        return obs, {"segment": self.task.segments[k].name, "start": np.array(start, dtype=np.float64),
                     "goal": np.array(goal, dtype=np.float64)}

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() before step()")
        try:
            raw = np.asarray(action)
            if raw.dtype == bool or raw.dtype.kind not in "iuf":
                raise TypeError
            a = raw.astype(np.float64)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"action must be 4 torques in N m (numbers), got {action!r:.60}") from None
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,) [tau_FL, tau_FR, tau_RL, tau_RR] in N m, got {a.shape}")
        tr = mdp.transition(self.state, a[None], self.task.maps, self.params)
        self.state = tr.state
        self._last_obs = tr.obs[0]
        self._ended = bool(tr.terminated[0] or tr.truncated[0])
        return tr.obs[0], float(tr.reward[0]), bool(tr.terminated[0]), bool(tr.truncated[0]), _info(tr, 0)

    def render(self):
        if self.render_mode != "rgb_array" or self.state is None:
            return None
        from vinepaper.sim.render import render_frame

        s = self.state
        return render_frame(self.task.segments[int(s.map_id[0])].map.grid, s.robot[0], s.goal[0])


def mdp_params(params: MDPParams | dict | None, overrides: dict, render_mode: str | None = None) -> MDPParams:
    """The MDP parameters of an env shell: ``params`` (or a dict of them) with ``overrides`` (fields of
    :class:`MDPParams`, unknown names rejected), after checking ``render_mode``."""
    from vinepaper.config import from_dict

    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"unknown render_mode {render_mode!r}: use None or 'rgb_array'")
    base = params if isinstance(params, MDPParams) else from_dict(MDPParams, params)
    return from_dict(MDPParams, {**_shallow(base), **overrides}) if overrides else base


def _shallow(params: MDPParams) -> dict:
    return {f: getattr(params, f) for f in MDPParams.__dataclass_fields__}
