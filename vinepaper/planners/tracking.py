r"""Executing a geometric path on the robot: a pure-pursuit tracker that outputs the four track torques.

The paper leaves CHOMP and STOMP unevaluated because they emit geometry, not motion, and names the fix:
pair each with a tracking controller on the same platform model (Sec. 3.4). This is that controller.

Per control step (dt = 0.05 s):

1. **Pure pursuit.** The lookahead point is the first path point at least ``lookahead`` metres ahead of the
   closest point (the closest-point index never moves backwards). With ``alpha`` its bearing relative to the
   heading, the path curvature is ``kappa = 2 sin(alpha) / L``.
2. **Speed profile.** ``v_ref = min(v_cruise, sqrt(a_lat / |kappa|), v_safe, v_stop)`` with
   ``v_safe = 2 (1 - T_diff)`` from the hitbox (the MDP's eq. 13) and ``v_stop`` a braking ramp to the path's
   end; the robot turns on the spot (``v_ref = 0``) while ``|alpha| > turn_in_place``.
3. **Torques.** Inverting eq. 3 with first-order tracking of ``v_ref`` and ``omega_ref = v_ref kappa``
   (turning on the spot: ``omega_ref = k_turn alpha``) gives the total and differential forces; each side's
   force is split over its two motors and converted by eq. 1, clipped to +-10 N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinepaper.sim import robot, terrain
from vinepaper.sim.layout import TEST_MAX_STEPS
from vinepaper.sim.robot import RobotParams


@dataclass(frozen=True)
class TrackerParams:
    """Settings of :func:`track_path`."""

    lookahead: float = 0.6  # [m] pure-pursuit lookahead distance L
    v_cruise: float = 2.0  # [m/s] top speed of the profile
    a_lat: float = 1.5  # [m/s^2] lateral acceleration limit: v <= sqrt(a_lat / |kappa|)
    a_brake: float = 1.5  # [m/s^2] braking ramp to the end of the path
    use_v_safe: bool = True  # cap the speed by v_safe = 2 (1 - T_diff) (eq. 13)
    v_min: float = 0.3  # [m/s] floor of the profile while driving
    turn_in_place: float = 1.2  # [rad] bearing beyond which the robot turns on the spot
    k_turn: float = 3.0  # [1/s] yaw-rate gain when turning on the spot
    tau_v: float = 0.3  # [s] time constant of the speed loop
    tau_w: float = 0.2  # [s] time constant of the yaw-rate loop
    torque_limit: float = 10.0  # [N m] motor limit (eq. 7)
    goal_radius: float = 0.3  # [m] the path is done within this distance of its end
    max_steps: int = TEST_MAX_STEPS  # [steps] of :func:`track_path` (the episode loop has its own limit)


@dataclass(frozen=True)
class TrackResult:
    """An executed trajectory.

    :param states: ``(T + 1, 7)`` robot states, the start first.
    :param torques: ``(T, 4)`` commanded torques [N m].
    :param reached: whether the run finished: for :func:`track_path`, the robot came within ``goal_radius`` of the
        path's end; driven through the episode loop, it reached every waypoint in order (the MDP's rule).
    :param cross_track: ``(T + 1,)`` [m] distance from the robot to the path polyline.
    :param end_reason: why the run ended: ``"goal"``, ``"step_limit"``, or where the episode loop drove it
        (:func:`vinepaper.experiments.baselines.follow_paths`) any of its end reasons.
    """

    states: np.ndarray
    torques: np.ndarray
    reached: bool
    cross_track: np.ndarray
    end_reason: str = ""

    @property
    def points(self) -> np.ndarray:
        return self.states[:, :2]

    @property
    def n_steps(self) -> int:
        return len(self.torques)


def distance_to_polyline(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance [m] of each of ``points`` ``(n, 2)`` to the polyline ``path`` ``(k, 2)``."""
    points = np.asarray(points, dtype=np.float64)
    path = np.asarray(path, dtype=np.float64)
    if len(path) == 1:
        return np.hypot(*(points - path[0]).T)
    a, b = path[:-1], path[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-18)
    ap = points[:, None, :] - a[None]
    u = np.clip((ap * ab[None]).sum(axis=2) / denom[None], 0.0, 1.0)
    proj = a[None] + u[..., None] * ab[None]
    return np.sqrt(((points[:, None, :] - proj) ** 2).sum(axis=2)).min(axis=1)


def _resample(path: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.hypot(*np.diff(path, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    path = path[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    if s[-1] == 0:
        return path[:1]
    n = max(int(math.ceil(s[-1] / spacing)) + 1, 2)
    q = np.linspace(0, s[-1], n)
    return np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], axis=1)


@dataclass(frozen=True)
class Pursuit:
    """One control step of the tracker (:func:`pursuit_step`): its four torques [N m], the closest-point index it
    moved to, and what it steered by — the lookahead point [m], its bearing ``alpha`` [rad] relative to the
    heading, the path's arc length [m] left to the end, and the reference speed [m/s] and yaw rate [rad/s]."""

    torque: np.ndarray
    idx: int
    lookahead: tuple[float, float]
    alpha: float
    remaining: float
    v_ref: float
    w_ref: float


def prepare_path(path_m) -> tuple[np.ndarray, np.ndarray]:
    """``path_m`` resampled every 5 cm, as the tracker follows it, and the arc length [m] at each point."""
    path = _resample(np.asarray(path_m, dtype=np.float64), 0.05)
    return path, np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def pursuit_step(state, path: np.ndarray, s_along: np.ndarray, idx: int, *, grid=None,
                 params: TrackerParams | None = None, robot_params: RobotParams | None = None) -> Pursuit:
    """The tracker's control law for one step from ``state`` (steps 1-3 above) along ``path`` (with its arc length
    ``s_along``: :func:`prepare_path`), its closest point searched from ``idx`` on (it never moves backwards)."""
    tp = params or TrackerParams()
    rp = robot_params or RobotParams()
    win = 40  # closest-point search window (points) ahead of the last one
    motor = rp.r_s / rp.eta_drive  # torque per newton of track force
    x, y, th, v, w = state[0], state[1], state[2], state[3], state[4]
    hi = min(idx + win, len(path))
    d = np.hypot(path[idx:hi, 0] - x, path[idx:hi, 1] - y)
    idx = idx + int(np.argmin(d))
    target = int(np.searchsorted(s_along, s_along[idx] + tp.lookahead))
    tx, ty = path[min(target, len(path) - 1)]
    alpha = (math.atan2(ty - y, tx - x) - th + math.pi) % (2 * math.pi) - math.pi
    dist = max(math.hypot(tx - x, ty - y), 1e-6)
    kappa = 2.0 * math.sin(alpha) / dist
    remaining = s_along[-1] - s_along[idx] + math.hypot(path[idx, 0] - x, path[idx, 1] - y)
    if abs(alpha) > tp.turn_in_place:
        v_ref, w_ref = 0.0, tp.k_turn * alpha
    else:
        v_ref = min(tp.v_cruise, math.sqrt(tp.a_lat / max(abs(kappa), 1e-9)),
                    math.sqrt(2 * tp.a_brake * max(remaining, 0.0)) + tp.v_min)
        if tp.use_v_safe and grid is not None:
            v_ref = min(v_ref, 2.0 * (1.0 - float(terrain.hitbox(grid, x, y).mean())))
        v_ref = max(v_ref, tp.v_min)
        w_ref = v_ref * kappa
    f_sum = rp.m * (v_ref - v) / tp.tau_v + rp.b_v * v
    f_diff = (rp.J_z * (w_ref - w) / tp.tau_w + rp.b_omega * w) / rp.y_offset
    left, right = 0.5 * (f_sum - f_diff), 0.5 * (f_sum + f_diff)  # per side
    m_l = float(np.clip(0.5 * left * motor, -tp.torque_limit, tp.torque_limit))
    m_r = float(np.clip(0.5 * right * motor, -tp.torque_limit, tp.torque_limit))
    return Pursuit(np.array([m_l, m_r, m_l, m_r]), idx, (float(tx), float(ty)), float(alpha), float(remaining),
                   float(v_ref), float(w_ref))


def track_path(path_m, start_theta: float, *, grid=None, params: TrackerParams | None = None,
               robot_params: RobotParams | None = None, dt: float = robot.DT) -> TrackResult:
    """Drive the robot along ``path_m`` ``(k, 2)`` [m] from its first point, at rest, heading ``start_theta`` [rad],
    on the robot model alone: the warm-up's demonstrations (:mod:`vinepaper.agents.demos`), which replay its
    torques. An evaluation drives the tracker through the episode loop instead
    (:func:`vinepaper.experiments.baselines.follow_paths`).

    :param grid: the passability grid the robot drives on (for ``v_safe``); None treats the ground as free.
    :return: :class:`TrackResult`; the run stops at the path's end or after ``max_steps``.
    """
    tp = params or TrackerParams()
    rp = robot_params or RobotParams()
    path, s_along = prepare_path(path_m)
    end = path[-1]
    state = robot.initial_state(path[0, 0], path[0, 1], start_theta)
    states, torques = [state], []
    idx = 0
    reached = False
    for _ in range(tp.max_steps):
        if math.hypot(end[0] - state[0], end[1] - state[1]) < tp.goal_radius:
            reached = True
            break
        p = pursuit_step(state, path, s_along, idx, grid=grid, params=tp, robot_params=rp)
        idx, tq = p.idx, p.torque
        state = robot.step(state, tq, rp, dt)
        states.append(state)
        torques.append(tq)
    states = np.array(states)
    return TrackResult(states, np.array(torques).reshape(-1, 4), reached, distance_to_polyline(states[:, :2], path),
                       "goal" if reached else "step_limit")
