"""A plain, per-robot implementation of one MDP step, written the way the authors' MATLAB does it: scalar
arithmetic and a window read cell by cell.

It is not used by the environments. It exists as the speed baseline of ``benchmarks/bench_env.py`` and as
an independent cross-check of :func:`vinepaper.sim.mdp.transition` (``tests/test_reference.py``).
"""

from __future__ import annotations

import math

from vinepaper.sim.layout import REWARD_TERMS
from vinepaper.sim.mdp import MDPParams


def reference_step(robot, action, goal, d_prev, t, past, grid, params: MDPParams | None = None):
    """One MDP step of one robot with plain Python scalars and loops.

    :return: ``(new_robot, obs, reward, reason_name, terms)``.
    """
    params = params or MDPParams()
    p, rp = params.robot, params.reward
    lim = params.action_limit
    f_max = p.mu * p.m * p.g / 4.0
    forces = []
    for a in action:
        a = min(max(a, -lim), lim)
        forces.append(min(max(p.eta_drive * a / p.r_s, -f_max), f_max))
    f_left, f_right = forces[0] + forces[2], forces[1] + forces[3]
    x, y, th, v, w, z, zd = robot
    a_long = (f_left + f_right - p.b_v * v) / p.m
    a_yaw = ((f_right - f_left) * p.y_offset - p.b_omega * w) / p.J_z
    z_dd = (-p.k_s * (z - p.z_eq) - p.c_s * zd + p.k_p * (p.z_cmd - z) - p.k_d * zd - p.m * p.g) / p.m
    dt = params.dt
    v = min(max(v + a_long * dt, -p.v_max), p.v_max)
    w = w + a_yaw * dt
    zd = zd + z_dd * dt
    if abs(w) < p.omega_eps:
        x, y = x + v * dt * math.cos(th), y + v * dt * math.sin(th)
    else:
        th_new = th + w * dt
        x, y = x + v / w * (math.sin(th_new) - math.sin(th)), y - v / w * (math.cos(th_new) - math.cos(th))
        th = th_new
    z = z + zd * dt
    th = (th + math.pi) % (2 * math.pi) - math.pi
    t += 1

    rows, cols = len(grid), len(grid[0])
    res = params.resolution
    rc, cc = math.floor(x / res + 0.5), math.floor(y / res + 0.5)
    window = []
    for i in range(20):
        for j in range(20):
            r, c = rc + i - 10, cc + j - 10
            window.append(grid[r][c] if 0 <= r < rows and 0 <= c < cols else 1.0)
    hit = [window[i * 20 + j] for i in range(8, 13) for j in range(8, 13)]
    t_diff = sum(hit) / 25.0
    n_ones = sum(1 for h in hit if h >= 1.0)

    dx, dy = goal[0] - x, goal[1] - y
    d = math.hypot(dx, dy)
    e = (math.atan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi
    r_progress = rp.progress_weight * (d_prev - d) if v < rp.progress_gate else 0.0
    r_heading = rp.heading_bias - rp.heading_weight * (e / math.pi) ** 2
    v_safe = rp.v_safe_max * (1.0 - t_diff)
    r_speed = rp.speed_weight * (abs(v) - v_safe) ** 2 if abs(v) > v_safe else 0.0

    if not (0 <= rc < rows and 0 <= cc < cols):
        reason = "off_map"
    elif n_ones >= params.collision_cells:
        reason = "collision"
    elif d < rp.goal_radius:
        reason = "goal"
    elif t >= params.entrapment_after and math.hypot(x - past[0], y - past[1]) < params.entrapment_distance:
        reason = "entrapment"
    elif t >= params.max_steps:
        reason = "step_limit"
    else:
        reason = "none"
    if reason == "goal":
        r_fin = rp.goal_reward
    elif reason == "none" or (reason == "step_limit" and not params.step_limit_is_failure):
        r_fin = 0.0
    else:
        r_fin = -rp.failure_penalty
    reward = r_fin + r_progress + r_heading - r_speed
    d0_ratio = None  # the caller knows d0
    obs_kin = [math.sin(th), math.cos(th), math.sin(e), math.cos(e), d0_ratio, v / params.v_norm,
               w / params.omega_norm]
    terms = dict(zip(REWARD_TERMS, (r_fin, r_progress, r_heading, r_speed), strict=True))
    return [x, y, th, v, w, z, zd], obs_kin + window, reward, reason, terms
