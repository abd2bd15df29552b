# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 — The four-track robot model
#
# The paper (Sec. 3.1) simulates a simplified four-track vineyard robot. This notebook derives the model
# from its equations, shows how the friction limit shapes the response to torque, and measures the claim
# that integrating the pose along a circular arc "keeps the numerical trajectory error small".
#
# Everything computed here comes from `vinepaper.sim.robot`; the notebook only sets up experiments and plots.

# %% tags=["parameters"]
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
t_end = 20.0  # [s] horizon of the step responses
reference_substeps = 100  # fine-step reference: dt / reference_substeps
turn_seconds = 10.0  # [s] length of the integration-error manoeuvre

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import Markdown

from vinepaper.analysis.plotting import plot_saturation, plot_series, save_figure
from vinepaper.analysis.tables import save_table
from vinepaper.paths import figures_out
from vinepaper.sim import robot
from vinepaper.sim.layout import ACTION_LIMIT

fig_dir = figures_out(figures_dir)
print(f"figures go to {fig_dir}")
P = robot.RobotParams()
DT = robot.DT
n_steps = int(round(t_end / DT))
t = np.arange(n_steps + 1) * DT

# %% [markdown]
# ## State, input and parameters
#
# The state is $x = [x, y, \theta, v, \omega, z, \dot z]^T$ — planar pose, forward and yaw rates, chassis
# height and its rate — and the input the four motor torques $M = [M_{FL}, M_{FR}, M_{RL}, M_{RR}]^T$.
# $\theta = 0$ points down the map's rows (+x). The constants are those of the authors' model:

# %%
rows = [(f, getattr(P, f)) for f in P.__dataclass_fields__]
derived = [("F_max = mu m g / 4  [N] (eq. 2)", P.F_max),
           ("saturation torque F_max r_s / eta  [N m]", P.saturation_torque),
           ("terminal speed 4 F_max / b_v, uncapped  [m/s]", P.terminal_speed),
           ("static height of the vertical model  [m]", P.z_static)]
pd.DataFrame(rows + derived, columns=["parameter", "value"]).set_index("parameter")

# %% [markdown]
# ## Traction and its saturation (eqs. 1–2)
#
# Each torque becomes a tangential track force through the drive radius and gearbox efficiency,
# $F = \eta_{drive} M / r_s$, and friction caps it at $F_{max} = \mu m g / 4$. Beyond the torque at which
# a track saturates, more torque buys no acceleration; the numbers follow from the constants above:

# %%
Markdown(f"With the robot's {P.m:g} kg and $\\mu = {P.mu:g}$, $F_{{max}}$ = **{P.F_max:.2f} N** per track, reached "
         f"at $|M|$ = **{P.saturation_torque:.2f} N m**: {P.saturation_torque / ACTION_LIMIT:.0%} of the "
         f"{ACTION_LIMIT:g} N m the motors may command (eq. 7).")

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
plot_saturation(P, ax=ax)
ax.set_title("Track force saturates at $F_{max}$ = %.2f N (|M| = %.2f N m)" % (P.F_max, P.saturation_torque))
save_figure(fig, "01_traction_saturation", fig_dir, note="vinepaper notebook 01; robot constants of docs/model.md")
plt.show()

# %% [markdown]
# ## Longitudinal and yaw dynamics (eq. 3)
#
# With $F_L = F_{FL} + F_{RL}$ and $F_R = F_{FR} + F_{RR}$,
#
# $$a_{long} = \frac{F_L + F_R - b_v v}{m}, \qquad a_{yaw} = \frac{(F_R - F_L)\,y_{offset} - b_\omega \omega}{J_z}.$$
#
# Equal torques on all tracks drive straight: a first-order response towards $4F/b_v$ with time constant
# $m / b_v$, until the speed cap. Saturated tracks would go far faster without the cap, so the cap, not
# friction, bounds the speed the agents can reach:

# %%
Markdown(f"$m / b_v$ = **{P.speed_time_constant:.1f} s**; the cap is **{P.v_max:g} m/s**, while saturated tracks "
         f"would reach $4 F_{{max}} / b_v$ = **{P.terminal_speed:.1f} m/s** without it.")

# %%
responses = {}
for torque in (0.5, 1.0, 2.0, round(P.saturation_torque, 2), ACTION_LIMIT):
    traj = robot.simulate(robot.initial_state(), np.full((n_steps, 4), torque))
    responses[f"M = {torque:g} N m"] = traj[:, robot.V]
spins = {}
for torque in (0.1, 0.5, 2.0, ACTION_LIMIT):
    tq = np.tile([-torque, torque, -torque, torque], (n_steps, 1))
    traj = robot.simulate(robot.initial_state(), tq)
    spins[f"M = ±{torque:g} N m"] = traj[:, robot.OMEGA]

fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
plot_series(t, responses, ylabel="forward speed v [m/s]", ax=axes[0])
axes[0].axhline(P.v_max, color="0.4", ls="--", lw=0.8)
axes[0].set_title("Step response in v (all four tracks equal)")
plot_series(t, spins, ylabel="yaw rate ω [rad/s]", ax=axes[1])
axes[1].set_yscale("symlog", linthresh=1)
axes[1].set_title("Step response in ω (left back, right forward)")
save_figure(fig, "01_step_responses", fig_dir, note="vinepaper notebook 01")
plt.show()

# %% [markdown]
# The yaw rate has no cap. Only the agents' restraint (and the heading reward) keeps it small:

# %%
Markdown(f"Its time constant is $J_z / b_\\omega$ = **{P.yaw_time_constant:.0f} s**, and with the tracks saturated "
         f"against each other it heads for $4 F_{{max}} y_{{offset}} / b_\\omega$ = **{P.terminal_yaw_rate:.0f} rad/s**.")

# %% [markdown]
# ## Turning on the spot
#
# Opposite torques on the two sides give $F_L + F_R = 0$: $v$ stays exactly zero and the robot spins in
# place. Unequal torques on the two sides draw an arc of radius $v / \omega$.

# %%
spin = robot.simulate(robot.initial_state(x=1.0, y=1.0), np.tile([-1.0, 1.0, -1.0, 1.0], (60, 1)))
arcs = {f"left {lft:g}, right {rgt:g} N m": robot.simulate(robot.initial_state(),
                                                            np.tile([lft, rgt, lft, rgt], (n_steps, 1)))
        for lft, rgt in [(1.0, 1.2), (1.0, 1.6), (0.5, 2.0)]}
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
t_spin = np.arange(len(spin)) * DT
axes[0].plot(t_spin, np.unwrap(spin[:, robot.THETA]), label="θ [rad]")
axes[0].plot(t_spin, spin[:, robot.X] - 1.0, label="x - x0 [m]")
axes[0].plot(t_spin, spin[:, robot.Y] - 1.0, "--", label="y - y0 [m]")
axes[0].set_title("on the spot (±1 N m): θ turns %.1f rad in 3 s, (x, y) moves %.0e m"
                  % (np.unwrap(spin[:, robot.THETA])[-1] - spin[0, robot.THETA],
                     np.hypot(spin[-1, 0] - 1.0, spin[-1, 1] - 1.0)), fontsize=9)
axes[0].set_xlabel("time [s]")
axes[0].legend(fontsize=8)
for label, traj in arcs.items():
    axes[1].plot(traj[:, robot.Y], traj[:, robot.X], label=label)
axes[1].set_aspect("equal")
axes[1].invert_yaxis()
axes[1].set_xlabel("y [m]")
axes[1].set_ylabel("x [m] (down the rows)")
axes[1].legend(fontsize=8)
axes[1].set_title("differential steering, %g s from rest" % t_end, fontsize=9)
save_figure(fig, "01_turning", fig_dir, note="vinepaper notebook 01")
plt.show()

# %% [markdown]
# ## The vertical sub-model
#
# $\ddot z = (-k_s (z - z_{eq}) - c_s \dot z + k_p (z_{cmd} - z) - k_d \dot z - m g) / m$: a suspension with an
# active height controller. It does not feed back into the planar motion. Its static equilibrium is
# $z^* = (k_s z_{eq} + k_p z_{cmd} - m g) / (k_s + k_p)$; the authors' notes quote 0.1867 m (docs/model.md#vertical-model), the formula gives
# 0.1871 m. Episodes start at $z = 0$, as in the authors' code, so every episode opens with the chassis
# rising to that height in about half a second.

# %%
zs = robot.simulate(robot.initial_state(), np.zeros((40, 4)))
fig, ax = plt.subplots(figsize=(6, 3))
plot_series(np.arange(41) * DT, {"z": zs[:, robot.Z]}, ylabel="chassis height z [m]", ax=ax)
ax.axhline(P.z_static, color="C3", ls="--", lw=0.8)
ax.set_title("vertical sub-model from z = 0: settles at %.4f m" % zs[-1, robot.Z])
save_figure(fig, "01_vertical_model", fig_dir, note="vinepaper notebook 01")
plt.show()

# %% [markdown]
# ## Arc versus Euler integration: how much does the arc buy?
#
# One step of $dt = 0.05$ s first updates $v$, $\omega$ and $\dot z$ (semi-implicit), then moves the pose
# with the *new* rates along the exact circular arc about the instantaneous centre of rotation (a straight
# line when $|\omega| < 10^{-6}$). Plain Euler moves along the old heading instead. We measure both against a
# reference that integrates the same zero-order-hold torques with a step `reference_substeps` times smaller.
#
# Two manoeuvres separate the two sources of error: a **steady turn** (rates constant, so only the pose
# integration errs) and a **manoeuvre from rest** with a torque change half-way (rates change, so the
# first-order velocity update errs too).

# %%
steady = np.array([0.2, 0.3, 0.2, 0.3])  # steady state: v = 2.5 m/s, omega = 3.75 rad/s
n_turn = int(round(turn_seconds / DT))
studies = {
    "steady turn (v = 2.5 m/s, ω = 3.75 rad/s)": robot.compare_integrators(
        robot.initial_state(v=2.5, omega=3.75), np.tile(steady, (n_turn, 1)), substeps=reference_substeps),
    "manoeuvre from rest": robot.compare_integrators(
        robot.initial_state(),
        np.vstack([np.tile([2.0, 4.0, 2.0, 4.0], (n_turn // 2, 1)), np.tile([3.0, 1.5, 3.0, 1.5], (n_turn - n_turn // 2, 1))]),
        substeps=reference_substeps),
}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
summary = []
for ax, (name, out) in zip(axes, studies.items(), strict=True):
    plot_series(out["t"], {"arc (the paper's)": out["err_arc"], "Euler": out["err_euler"]},
                ylabel="position error vs. reference [m]", ax=ax)
    ax.set_title(name, fontsize=10)
    summary.append((name, out["err_arc"].max(), out["err_euler"].max()))
save_figure(fig, "01_integration_error", fig_dir, note=f"vinepaper notebook 01; reference dt = {DT}/{reference_substeps} s")
plt.show()
integration = pd.DataFrame(summary, columns=["manoeuvre", "max error, arc [m]", "max error, Euler [m]"])
save_table(integration.assign(**{c: integration[c].map("{:.3g}".format) for c in integration.columns[1:]}),
           "01_integration_error", fig_dir,
           note=f"vinepaper notebook 01; {turn_seconds:g} s manoeuvres; reference dt = {DT}/{reference_substeps} s")
integration

# %% [markdown]
# **What the measurement says.** On the steady turn the arc is exact to rounding while Euler drifts by
# centimetres per second of driving: the arc removes the pose-integration error entirely. From rest, both
# schemes carry the same first-order error of the semi-implicit velocity update, which dominates: there the
# arc is no better than Euler (here it is even slightly worse, the two errors partly cancelling for Euler).
# So the paper's claim holds for what the arc integrates — the pose — but the overall trajectory error at
# $dt = 0.05$ s is set by the velocity update. The sweep below shows both are first order in $dt$.

# %%
sweep = []
for dt in (0.1, 0.05, 0.025, 0.0125):
    n = int(round(turn_seconds / dt))
    tq = np.vstack([np.tile([2.0, 4.0, 2.0, 4.0], (n // 2, 1)), np.tile([3.0, 1.5, 3.0, 1.5], (n - n // 2, 1))])
    out = robot.compare_integrators(robot.initial_state(), tq, dt=dt, substeps=max(2, int(reference_substeps * dt / DT)))
    sweep.append((dt, out["err_arc"].max(), out["err_euler"].max()))
sweep = np.array(sweep)
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.loglog(sweep[:, 0], sweep[:, 1], "o-", label="arc")
ax.loglog(sweep[:, 0], sweep[:, 2], "s--", label="Euler")
ax.loglog(sweep[:, 0], sweep[0, 1] * sweep[:, 0] / sweep[0, 0], ":", color="0.5", label="slope 1")
ax.set_xlabel("dt [s]")
ax.set_ylabel("max position error [m]")
ax.legend()
ax.set_title("manoeuvre from rest: both first order in dt", fontsize=10)
save_figure(fig, "01_integration_error_vs_dt", fig_dir, note="vinepaper notebook 01")
plt.show()
