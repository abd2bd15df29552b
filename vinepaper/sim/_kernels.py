"""Compiled (numba) kernels behind :func:`vinepaper.sim.robot.step` and :func:`vinepaper.sim.mdp.transition`.

These loops over robots are the one implementation of the dynamics, observation, reward and episode end; the
public functions in :mod:`vinepaper.sim.robot` and :mod:`vinepaper.sim.mdp` validate inputs, allocate outputs and call
them. Compiled code keeps one robot's step at a few microseconds (numpy's per-call overhead would cost ~100)
and 1024 robots well past a million steps per second. ``cache=True`` stores the machine code under
``__pycache__`` so only the first process compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vinepaper.sim.layout import (
    COLLISION,
    ENTRAPMENT,
    GOAL,
    HITBOX,
    NON_FINITE,
    NONE,
    OBS_KIN,
    OFF_MAP,
    STEP_LIMIT,
    WINDOW,
    WINDOW_CENTER,
)

#: The parameter vectors' layouts, declared once: (index name in the kernels, attribute of the parameters).
#: :func:`robot_vector` and :func:`mdp_vector` pack by these; the kernels read ``p[M]``, ``q[DT]``, ...
ROBOT_LAYOUT = (("M", "m"), ("JZ", "J_z"), ("YOFF", "y_offset"), ("RS", "r_s"), ("MU", "mu"), ("ETA", "eta_drive"),
                ("BV", "b_v"), ("BW", "b_omega"), ("G", "g"), ("KS", "k_s"), ("CS", "c_s"), ("ZEQ", "z_eq"),
                ("ZCMD", "z_cmd"), ("KP", "k_p"), ("KD", "k_d"), ("VMAX", "v_max"), ("WEPS", "omega_eps"))
MDP_LAYOUT = (("DT", "dt"), ("LIM", "action_limit"), ("MAXSTEPS", "max_steps"), ("STEPFAIL", "step_limit_is_failure"),
              ("TRAP_AFTER", "entrapment_after"), ("TRAP_WIN", "entrapment_window"),
              ("TRAP_DIST", "entrapment_distance"), ("NCOLL", "collision_cells"), ("VNORM", "v_norm"),
              ("WNORM", "omega_norm"), ("RES", "resolution"), ("GOALR", "reward.goal_reward"),
              ("FAILP", "reward.failure_penalty"), ("GOALRAD", "reward.goal_radius"),
              ("PROGW", "reward.progress_weight"), ("PROGGATE", "reward.progress_gate"),
              ("HEADB", "reward.heading_bias"), ("HEADW", "reward.heading_weight"),
              ("SPEEDW", "reward.speed_weight"), ("VSAFE", "reward.v_safe_max"), ("DRATIO", None))
# numba reads these module globals as compile-time constants
M, JZ, YOFF, RS, MU, ETA, BV, BW, G, KS, CS, ZEQ, ZCMD, KP, KD, VMAX, WEPS = range(len(ROBOT_LAYOUT))
(DT, LIM, MAXSTEPS, STEPFAIL, TRAP_AFTER, TRAP_WIN, TRAP_DIST, NCOLL, VNORM, WNORM, RES,
 GOALR, FAILP, GOALRAD, PROGW, PROGGATE, HEADB, HEADW, SPEEDW, VSAFE, DRATIO) = range(len(MDP_LAYOUT))
assert all(globals()[k] == i for i, (k, _) in enumerate(ROBOT_LAYOUT))
assert all(globals()[k] == i for i, (k, _) in enumerate(MDP_LAYOUT))

TWO_PI = 2.0 * math.pi
HB_LO = WINDOW_CENTER - HITBOX // 2  # first window row/column of the hitbox
HB_HI = HB_LO + HITBOX
HB_CELLS = float(HITBOX * HITBOX)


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
    r = min(max(row, -WINDOW_CENTER), h + WINDOW_CENTER) - WINDOW_CENTER + pad
    c = min(max(col, -WINDOW_CENTER), w + WINDOW_CENTER) - WINDOW_CENTER + pad
    hit_sum = 0.0
    n_ones = 0
    for a in range(WINDOW):
        for b in range(WINDOW):
            val = stack[m, r + a, c + b]
            obs[i, OBS_KIN + a * WINDOW + b] = val
            if HB_LO <= a < HB_HI and HB_LO <= b < HB_HI:
                hit_sum += val
                if val >= 1.0:
                    n_ones += 1
    on_map = 0 <= row < h and 0 <= col < w
    return hit_sum, n_ones, on_map


@njit(cache=True, inline="always")
def _goal_geometry(x, y, th, gx, gy):
    """Distance and wrapped heading error from (x, y, th) to the goal."""
    dx = gx - x
    dy = gy - y
    return math.hypot(dx, dy), _wrap(math.atan2(dy, dx) - th)


@njit(cache=True, inline="always")
def _fill_kinematics(obs, i, th, e, d, d0, v, w, q):
    """Write the kinematic/navigation part (eq. 5) into obs[i, :7]: the one place the observation is laid out."""
    obs[i, 0] = math.sin(th)
    obs[i, 1] = math.cos(th)
    obs[i, 2] = math.sin(e)
    obs[i, 3] = math.cos(e)
    obs[i, 4] = min(d / max(d0, 1e-9), q[DRATIO])
    obs[i, 5] = v / q[VNORM]
    obs[i, 6] = w / q[WNORM]


@njit(cache=True)
def observe(robot, goal, d0, map_id, stack, shapes, pad, q, obs):
    """Observations (eqs. 4-6) of N robots into ``obs`` ``(N, 407)``."""
    for i in range(robot.shape[0]):
        x, y, th = robot[i, 0], robot[i, 1], robot[i, 2]
        row = int(math.floor(x / q[RES] + 0.5))
        col = int(math.floor(y / q[RES] + 0.5))
        _fill_window(obs, i, stack, shapes, pad, map_id[i], row, col)
        d, e = _goal_geometry(x, y, th, goal[i, 0], goal[i, 1])
        _fill_kinematics(obs, i, th, e, d, d0[i], robot[i, 3], robot[i, 4], q)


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
        t_diff = hit_sum / HB_CELLS

        d, e = _goal_geometry(x, y, th, goal[i, 0], goal[i, 1])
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
        _fill_kinematics(obs, i, th, e, d, d0[i], v, new_robot[i, 4], q)


def _get(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def robot_vector(params) -> np.ndarray:
    """Pack :class:`~vinepaper.sim.robot.RobotParams` in the kernels' layout (:data:`ROBOT_LAYOUT`)."""
    return np.array([float(_get(params, name)) for _, name in ROBOT_LAYOUT], dtype=np.float64)


def mdp_vector(params, distance_ratio_max: float) -> np.ndarray:
    """Pack :class:`~vinepaper.sim.mdp.MDPParams` (with its RewardParams) in the kernels' layout
    (:data:`MDP_LAYOUT`); the last slot is the cap of the observed distance ratio."""
    return np.array([float(_get(params, name)) if name else float(distance_ratio_max) for _, name in MDP_LAYOUT],
                    dtype=np.float64)
