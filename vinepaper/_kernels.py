"""Compiled (numba) kernels behind :func:`vinepaper.robot.step` and :func:`vinepaper.mdp.transition`.

These loops over robots are the one implementation of the dynamics, observation, reward and episode end; the
public functions in :mod:`vinepaper.robot` and :mod:`vinepaper.mdp` validate inputs, allocate outputs and call
them. Compiled code keeps one robot's step at a few microseconds (numpy's per-call overhead would cost ~100)
and 1024 robots well past a million steps per second. ``cache=True`` stores the machine code under
``__pycache__`` so only the first process compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# robot parameter vector layout (vinepaper.robot.RobotParams)
M, JZ, YOFF, RS, MU, ETA, BV, BW, G, KS, CS, ZEQ, ZCMD, KP, KD, VMAX, WEPS = range(17)
# MDP parameter vector layout (vinepaper.mdp.MDPParams and RewardParams)
(DT, LIM, MAXSTEPS, STEPFAIL, TRAP_AFTER, TRAP_WIN, TRAP_DIST, NCOLL, VNORM, WNORM, RES,
 GOALR, FAILP, GOALRAD, PROGW, PROGGATE, HEADB, HEADW, SPEEDW, VSAFE, DRATIO) = range(21)

# episode-end reasons, as vinepaper.mdp.REASONS
NONE, GOAL, COLLISION, OFF_MAP, ENTRAPMENT, STEP_LIMIT, NON_FINITE = range(7)
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _wrap(a):
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True, inline="always")
def _step1(x, y, th, v, w, z, zd, t0, t1, t2, t3, p, dt, arc):
    """One robot, one step (eqs. 1-3, vertical model, arc/line pose update, speed cap, theta wrap)."""
    f_max = p[MU] * p[M] * p[G] / 4.0
    k = p[ETA] / p[RS]
    f0 = min(max(t0 * k, -f_max), f_max)
    f1 = min(max(t1 * k, -f_max), f_max)
    f2 = min(max(t2 * k, -f_max), f_max)
    f3 = min(max(t3 * k, -f_max), f_max)
    f_left = f0 + f2
    f_right = f1 + f3
    a_long = (f_left + f_right - p[BV] * v) / p[M]
    a_yaw = ((f_right - f_left) * p[YOFF] - p[BW] * w) / p[JZ]
    z_dd = (-p[KS] * (z - p[ZEQ]) - p[CS] * zd + p[KP] * (p[ZCMD] - z) - p[KD] * zd - p[M] * p[G]) / p[M]
    v = min(max(v + a_long * dt, -p[VMAX]), p[VMAX])
    w = w + a_yaw * dt
    zd = zd + z_dd * dt
    z = z + zd * dt
    if arc:
        if abs(w) < p[WEPS]:
            x = x + v * dt * math.cos(th)
            y = y + v * dt * math.sin(th)
        else:
            th_new = th + w * dt
            r = v / w
            x = x + r * (math.sin(th_new) - math.sin(th))
            y = y - r * (math.cos(th_new) - math.cos(th))
            th = th_new
    else:  # plain forward Euler on the pose, for comparison
        x = x + v * dt * math.cos(th)
        y = y + v * dt * math.sin(th)
        th = th + w * dt
    return x, y, _wrap(th), v, w, z, zd


@njit(cache=True)
def robot_step(state, torque, p, dt, arc, out):
    """``out[i] = step(state[i], torque[i])`` for ``(N, 7)`` states and ``(N, 4)`` torques."""
    for i in range(state.shape[0]):
        s = state[i]
        tq = torque[i]
        r = _step1(s[0], s[1], s[2], s[3], s[4], s[5], s[6], tq[0], tq[1], tq[2], tq[3], p, dt, arc)
        for k in range(7):
            out[i, k] = r[k]


@njit(cache=True, inline="always")
def _fill_window(obs, i, stack, shapes, pad, m, row, col):
    """Write the 20 x 20 window of cell (row, col) of map m into obs[i, 7:]; return (sum, n_ones) of its
    5 x 5 hitbox and whether the cell is on the map."""
    h = shapes[m, 0]
    w = shapes[m, 1]
    r = min(max(row, -10), h + 10) - 10 + pad
    c = min(max(col, -10), w + 10) - 10 + pad
    hit_sum = 0.0
    n_ones = 0
    for a in range(20):
        for b in range(20):
            val = stack[m, r + a, c + b]
            obs[i, 7 + a * 20 + b] = val
            if 8 <= a < 13 and 8 <= b < 13:
                hit_sum += val
                if val >= 1.0:
                    n_ones += 1
    on_map = 0 <= row < h and 0 <= col < w
    return hit_sum, n_ones, on_map


@njit(cache=True)
def observe(robot, goal, d0, map_id, stack, shapes, pad, q, obs):
    """Observations (eqs. 4-6) of N robots into ``obs`` ``(N, 407)``."""
    for i in range(robot.shape[0]):
        x, y, th = robot[i, 0], robot[i, 1], robot[i, 2]
        row = int(math.floor(x / q[RES] + 0.5))
        col = int(math.floor(y / q[RES] + 0.5))
        _fill_window(obs, i, stack, shapes, pad, map_id[i], row, col)
        dx = goal[i, 0] - x
        dy = goal[i, 1] - y
        d = math.hypot(dx, dy)
        e = _wrap(math.atan2(dy, dx) - th)
        obs[i, 0] = math.sin(th)
        obs[i, 1] = math.cos(th)
        obs[i, 2] = math.sin(e)
        obs[i, 3] = math.cos(e)
        obs[i, 4] = min(d / max(d0[i], 1e-9), q[DRATIO])
        obs[i, 5] = robot[i, 3] / q[VNORM]
        obs[i, 6] = robot[i, 4] / q[WNORM]


@njit(cache=True)
def transition(robot, action, goal, d0, d_prev, t, history, map_id, stack, shapes, pad, p, q,
               new_robot, new_t, distance, obs, reward, reason, terms):
    """One MDP step of N robots; writes every output array. ``history`` is updated in place.

    ``terms`` columns: r_fin, r_progress, r_heading, r_speed, t_diff, v_safe, distance.
    """
    lim = q[LIM]
    win = int(q[TRAP_WIN])
    for i in range(robot.shape[0]):
        s = robot[i]
        a = action[i]
        r = _step1(s[0], s[1], s[2], s[3], s[4], s[5], s[6],
                   min(max(a[0], -lim), lim), min(max(a[1], -lim), lim),
                   min(max(a[2], -lim), lim), min(max(a[3], -lim), lim), p, q[DT], True)
        finite = True
        for k in range(7):
            val = r[k]
            if not math.isfinite(val):
                finite = False
                val = 0.0
            new_robot[i, k] = val
        x, y, th, v = new_robot[i, 0], new_robot[i, 1], new_robot[i, 2], new_robot[i, 3]
        ti = t[i] + 1
        new_t[i] = ti
        slot = ti % win
        px, py = history[i, slot, 0], history[i, slot, 1]
        history[i, slot, 0] = x
        history[i, slot, 1] = y

        row = int(math.floor(x / q[RES] + 0.5))
        col = int(math.floor(y / q[RES] + 0.5))
        hit_sum, n_ones, on_map = _fill_window(obs, i, stack, shapes, pad, map_id[i], row, col)
        t_diff = hit_sum / 25.0

        dx = goal[i, 0] - x
        dy = goal[i, 1] - y
        d = math.hypot(dx, dy)
        e = _wrap(math.atan2(dy, dx) - th)
        r_progress = q[PROGW] * (d_prev[i] - d) if v < q[PROGGATE] else 0.0
        e_h = e / math.pi
        r_heading = q[HEADB] - q[HEADW] * e_h * e_h
        v_safe = q[VSAFE] * (1.0 - t_diff)
        excess = abs(v) - v_safe
        r_speed = q[SPEEDW] * excess * excess if excess > 0.0 else 0.0

        code = NONE
        if not finite:
            code = NON_FINITE
        elif not on_map:
            code = OFF_MAP
        elif n_ones >= q[NCOLL]:
            code = COLLISION
        elif d < q[GOALRAD]:
            code = GOAL
        elif ti >= q[TRAP_AFTER] and math.hypot(x - px, y - py) < q[TRAP_DIST]:
            code = ENTRAPMENT
        elif ti >= q[MAXSTEPS]:
            code = STEP_LIMIT
        reason[i] = code
        if code == GOAL:
            r_fin = q[GOALR]
        elif code == NONE or (code == STEP_LIMIT and q[STEPFAIL] == 0.0):
            r_fin = 0.0
        else:
            r_fin = -q[FAILP]
        if not finite:
            r_progress = 0.0
            r_heading = 0.0
            r_speed = 0.0
        reward[i] = r_fin + r_progress + r_heading - r_speed
        distance[i] = d
        terms[i, 0] = r_fin
        terms[i, 1] = r_progress
        terms[i, 2] = r_heading
        terms[i, 3] = r_speed
        terms[i, 4] = t_diff
        terms[i, 5] = v_safe
        terms[i, 6] = d

        obs[i, 0] = math.sin(th)
        obs[i, 1] = math.cos(th)
        obs[i, 2] = math.sin(e)
        obs[i, 3] = math.cos(e)
        obs[i, 4] = min(d / max(d0[i], 1e-9), q[DRATIO])
        obs[i, 5] = v / q[VNORM]
        obs[i, 6] = new_robot[i, 4] / q[WNORM]


def robot_vector(params) -> np.ndarray:
    """Pack :class:`~vinepaper.robot.RobotParams` in the kernels' layout."""
    names = ("m", "J_z", "y_offset", "r_s", "mu", "eta_drive", "b_v", "b_omega", "g", "k_s", "c_s", "z_eq",
             "z_cmd", "k_p", "k_d", "v_max", "omega_eps")
    return np.array([getattr(params, n) for n in names], dtype=np.float64)


def mdp_vector(params, distance_ratio_max: float) -> np.ndarray:
    """Pack :class:`~vinepaper.mdp.MDPParams` (with its RewardParams) in the kernels' layout."""
    rp = params.reward
    return np.array([
        params.dt, params.action_limit, params.max_steps, float(params.step_limit_is_failure),
        params.entrapment_after, params.entrapment_window, params.entrapment_distance, params.collision_cells,
        params.v_norm, params.omega_norm, params.resolution,
        rp.goal_reward, rp.failure_penalty, rp.goal_radius, rp.progress_weight, rp.progress_gate,
        rp.heading_bias, rp.heading_weight, rp.speed_weight, rp.v_safe_max, distance_ratio_max,
    ], dtype=np.float64)
