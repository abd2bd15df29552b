r"""MPPI: a sampling model-predictive controller on the project's own robot model, following a planned path
(beyond the paper: the classical opponent for dynamics-aware local control; Williams et al. 2017).

Per control step (dt = 0.05 s), from the robot's state:

1. **Sample.** ``K`` torque sequences of ``H`` steps around the nominal one (the previous plan shifted by a step):
   Gaussian noise of ``noise_std`` per motor, smoothed along the horizon (``u_t = a u_{t-1} + (1 - a) e_t`` with
   ``a = smoothing``, rescaled to keep its spread), clipped to the motor limit (eq. 7).
2. **Roll out** all ``K`` at once with :func:`vinepaper.sim.robot.step` (the dynamics the agents learn from).
3. **Cost** of each rollout, summed over the horizon: the MDP's own terms where they apply — impassability under
   the robot (the hitbox mean, eq. 13), a collision (at least 5 hitbox cells at 1.0), speed above ``v_safe``
   (eq. 12) — plus the squared distance to the path, the heading's misalignment with the path ahead and the effort,
   minus the arc length gained along the path.
4. **Update.** The nominal sequence moves to the exponentially weighted mean of the samples
   (``w ∝ exp(-(c - min c) / temperature)``); its first torque is applied, and the rest warm-starts the next step.

The ground terms are read from maps computed once per path (the hitbox mean and the collision flag of every
cell, the arc length of, distance to and direction along the path of every cell), so a rollout step is a few
array lookups. :func:`mppi_step` is MPPI as a controller: one robot's, inside the episode loop every agent is
evaluated by (:mod:`vinepaper.planners.following`; a path or several driven with it:
:func:`vinepaper.experiments.baselines.follow_paths`), so its runs end by the agents' rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinepaper.planners.tracking import _resample
from vinepaper.sim import robot
from vinepaper.sim.layout import COLLISION_CELLS, HITBOX, RESOLUTION
from vinepaper.sim.robot import RobotParams


@dataclass(frozen=True)
class MPPIParams:
    """Settings of :func:`mppi_step` (vinepaper's; to be chosen on validation scenarios, never on the benchmark)."""

    samples: int = 128  # K torque sequences per control step
    horizon: int = 40  # [steps] H: 2 s ahead
    temperature: float = 3.0  # lambda of the weights exp(-(c - min c) / lambda), in cost units
    noise_std: float = 4.0  # [N m] per motor and step
    smoothing: float = 0.7  # a of the noise's smoothing along the horizon (0: white)
    w_progress: float = 80.0  # per m of arc length gained along the path over the horizon
    w_deviation: float = 10.0  # per m^2 of distance to the path, per step
    w_impassability: float = 10.0  # per step, times the hitbox mean T_diff in [0, 1]
    w_collision: float = 5.0  # per step in collision (or off the map)
    w_speed: float = 5.0  # per (m/s)^2 above v_safe = 2 (1 - T_diff) per step: the MDP's eq. 12
    w_effort: float = 0.001  # per (N m)^2 per motor and step
    w_heading: float = 5.0  # per step, times 1 - cos of the heading's angle to the point ``heading_lookahead``
    # further along the path (0: off): a robot that must turn in place before it can gain arc length sees which way
    heading_lookahead: float = 1.0  # [m] along the path, from the nearest path point
    w_goal: float = 500.0  # once, for a rollout that reaches the path's end (then it costs nothing more): the MDP's
    # goal reward, so a short leg into rough ground is finished rather than avoided
    torque_limit: float = 10.0  # [N m] motor limit (eq. 7)
    goal_radius: float = 0.3  # [m] the path is done within this distance of its end
    seed: int = 0  # the sampling noise

    def __post_init__(self) -> None:
        from vinepaper.config import check_fields

        check_fields(self)
        for name in ("samples", "horizon"):
            if getattr(self, name) < 1:
                raise ValueError(f"MPPIParams.{name} must be >= 1, got {getattr(self, name)!r}")
        if not self.temperature > 0 or not self.noise_std >= 0 or not 0 <= self.smoothing < 1:
            raise ValueError("MPPIParams: temperature must be > 0, noise_std >= 0 and smoothing in [0, 1)")
        if not self.heading_lookahead > 0 or not self.w_heading >= 0:
            raise ValueError(f"MPPIParams: heading_lookahead is a distance ahead along the path (> 0 m) and w_heading "
                             f"a weight (>= 0), got {self.heading_lookahead!r} and {self.w_heading!r}")


@dataclass(frozen=True)
class GroundMaps:
    """Per-cell lookups for the cost, computed once per path: the hitbox mean, the collision flag, and the arc
    length [m] of the nearest path point, the distance [m] to the path, and the direction [rad] to the path point
    ``lookahead`` further along it (the path's end where less is left)."""

    t_diff: np.ndarray
    collision: np.ndarray
    arc: np.ndarray
    deviation: np.ndarray
    ahead: np.ndarray
    resolution: float = RESOLUTION

    def cells(self, xy: np.ndarray):
        """``(rows, cols, inside)`` of points ``(..., 2)`` [m] (nearest cell, as the hitbox's rounding)."""
        r = np.floor(xy[..., 0] / self.resolution + 0.5).astype(np.int64)
        c = np.floor(xy[..., 1] / self.resolution + 0.5).astype(np.int64)
        h, w = self.t_diff.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        return np.clip(r, 0, h - 1), np.clip(c, 0, w - 1), inside


def ground_maps(grid, path: np.ndarray, resolution: float = RESOLUTION, lookahead: float = 1.0) -> GroundMaps:
    """:class:`GroundMaps` of ``grid`` (passability in [0, 1], outside the grid impassable) and ``path`` ``(k, 2)``;
    ``lookahead`` [m]: how far along the path the direction map looks."""
    g = np.asarray(grid, dtype=np.float64)
    h, w = g.shape
    p = HITBOX // 2
    padded = np.pad(g, p, constant_values=1.0)
    ones = (padded >= 1.0).astype(np.int64)
    win = np.lib.stride_tricks.sliding_window_view
    t_diff = win(padded, (HITBOX, HITBOX)).mean(axis=(-1, -2))
    collision = win(ones, (HITBOX, HITBOX)).sum(axis=(-1, -2)) >= COLLISION_CELLS
    rows, cols = np.mgrid[0:h, 0:w]
    xy = np.stack([rows.ravel() * resolution, cols.ravel() * resolution], axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    arc = np.empty(len(xy))
    dev = np.empty(len(xy))
    near = np.empty(len(xy), dtype=np.int64)
    for lo in range(0, len(xy), 4096):  # nearest path point per cell, in chunks
        d = np.hypot(xy[lo:lo + 4096, None, 0] - path[None, :, 0], xy[lo:lo + 4096, None, 1] - path[None, :, 1])
        k = d.argmin(axis=1)
        arc[lo:lo + 4096], dev[lo:lo + 4096], near[lo:lo + 4096] = s[k], d[np.arange(len(k)), k], k
    target = path[np.minimum(np.searchsorted(s, s[near] + lookahead), len(path) - 1)]
    ahead = np.arctan2(target[:, 1] - xy[:, 1], target[:, 0] - xy[:, 0])
    return GroundMaps(t_diff, collision, arc.reshape(h, w), dev.reshape(h, w), ahead.reshape(h, w), resolution)


def rollout_cost(states0: np.ndarray, torques: np.ndarray, maps: GroundMaps, mp: MPPIParams, rp: RobotParams,
                 dt: float = robot.DT, end=None) -> np.ndarray:
    """``(K,)`` the cost of ``K`` torque sequences ``(K, H, 4)`` from the states ``(K, 7)``; ``end`` [m]: the
    path's end, whose reaching earns ``w_goal`` and ends the rollout's cost."""
    s = states0.copy()
    r0, c0, _ = maps.cells(s[:, :2])
    start_arc = maps.arc[r0, c0]
    cost = mp.w_effort * (torques**2).sum(axis=(1, 2))
    done = np.zeros(len(s), dtype=bool)
    final_arc = start_arc.copy()
    for t in range(torques.shape[1]):
        s = robot.step(s, torques[:, t], rp, dt)
        r, c, inside = maps.cells(s[:, :2])
        td = np.where(inside, maps.t_diff[r, c], 1.0)
        hit = ~inside | maps.collision[r, c]
        excess = np.maximum(np.abs(s[:, 3]) - 2.0 * (1.0 - td), 0.0)
        step_cost = (mp.w_impassability * td + mp.w_collision * hit + mp.w_speed * excess**2
                     + mp.w_deviation * np.where(inside, maps.deviation[r, c], 10.0) ** 2)
        if mp.w_heading:
            step_cost = step_cost + mp.w_heading * (1.0 - np.cos(s[:, 2] - maps.ahead[r, c]))
        cost += np.where(done, 0.0, step_cost)
        final_arc = np.where(done, final_arc, maps.arc[r, c])
        if end is not None:
            arrive = ~done & (np.hypot(s[:, 0] - end[0], s[:, 1] - end[1]) < mp.goal_radius)
            cost -= mp.w_goal * arrive
            done |= arrive
    cost -= mp.w_progress * (final_arc - start_arc)
    bad = ~np.isfinite(cost)
    cost[bad] = np.finfo(np.float64).max / 4
    return cost


def mppi_update(state: np.ndarray, nominal: np.ndarray, maps: GroundMaps, mp: MPPIParams, rp: RobotParams,
                rng: np.random.Generator, dt: float = robot.DT, end=None) -> tuple[np.ndarray, float]:
    """One MPPI iteration from ``state`` ``(7,)``: the updated nominal torque sequence ``(H, 4)`` and the cost of
    the nominal sequence it started from."""
    K, H = mp.samples, nominal.shape[0]
    e = rng.normal(0.0, 1.0, (K, H, 4))
    if mp.smoothing > 0:
        a = mp.smoothing
        for t in range(1, H):
            e[:, t] = a * e[:, t - 1] + math.sqrt(1 - a * a) * e[:, t]
    e *= mp.noise_std
    e[0] = 0.0  # the nominal sequence itself is one of the samples
    u = np.clip(nominal[None] + e, -mp.torque_limit, mp.torque_limit)
    cost = rollout_cost(np.repeat(state[None], K, axis=0), u, maps, mp, rp, dt, end)
    w = np.exp(-(cost - cost.min()) / mp.temperature)
    w /= w.sum()
    return np.clip((w[:, None, None] * u).sum(axis=0), -mp.torque_limit, mp.torque_limit), float(cost[0])


def mppi_step(path_m, grid, params: MPPIParams | None = None, robot_params: RobotParams | None = None,
              dt: float = robot.DT):
    """MPPI along ``path_m`` ``(k, 2)`` [m] on ``grid`` as a controller of
    :class:`vinepaper.planners.following.Following`: ``step(state) -> torque`` for one robot, which carries its
    nominal sequence (warm-started by a shift each step) and its noise generator (seeded ``params.seed``) from
    step to step."""
    mp = params or MPPIParams()
    rp = robot_params or RobotParams()
    path = _resample(np.asarray(path_m, dtype=np.float64), 0.05)
    maps = ground_maps(grid, path, lookahead=mp.heading_lookahead)
    rng = np.random.default_rng(mp.seed)
    nominal = np.zeros((mp.horizon, 4))
    end = path[-1]

    def step(state):
        nonlocal nominal
        nominal, _ = mppi_update(np.asarray(state, dtype=np.float64), nominal, maps, mp, rp, rng, dt, end)
        torque = nominal[0].copy()
        nominal = np.concatenate([nominal[1:], nominal[-1:]])  # warm start: shift by one step
        return torque

    return step
