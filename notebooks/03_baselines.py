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
# # 03 — Classical baselines: A*, weighted A*, CHOMP, STOMP, and what a query costs
#
# Sec. 3.4 of the paper implements four classical planners and evaluates only weighted A* (W-A*), because CHOMP
# and STOMP "emit a geometric trajectory with no associated speed profile or actuation". This notebook draws
# every planner's route on both test scenarios, measures them with the same metric functions the learned agents
# use, and goes one step further, as the paper suggests: it pairs each planner with a path-tracking controller
# on the same robot model and measures the trajectory the robot actually drives. It ends with the paper's
# central argument made measurable: what one query costs as the route grows and when the map changes.

# %% tags=["parameters"]
map_source = "auto"  # "auto" (aerial if available, else synthetic), "aerial" or "synthetic"
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
seed = 0  # seeds CHOMP's kicks, STOMP's rollouts, the synthetic map and the sweep's routes
chomp_iterations = 1000  # the paper's 1000
stomp_iterations = 200  # the paper's 200
sweep_lengths_m = [5, 10, 20, 40, 80, 120]  # straight-line lengths of the cost sweep's routes
measure_timings = False  # True: time the planners again (figures/timings/); False: show the committed timings

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from vinepaper.agents import networks
from vinepaper.analysis import paper
from vinepaper.analysis.plotting import plot_map, plot_trajectory, save_figure
from vinepaper.analysis.tables import load_timings, save_table, save_timings
from vinepaper.experiments import baselines
from vinepaper.paths import FIGURES, figures_out
from vinepaper.planners import querycost
from vinepaper.sim.world import World

world = World(map_source, seed=seed)
fig_dir = figures_out(figures_dir)
print(world.note, f"| figures go to {fig_dir}")
settings = {"chomp": {"n_iter": chomp_iterations}, "stomp": {"n_iter": stomp_iterations}}
runs = {s.name: baselines.run_baselines(s, planner_kwargs=settings, seed=seed) for s in world.tests}

# %% [markdown]
# ## The planners
#
# * **Basic A\*** — 8-connected, Manhattan heuristic, passability ignored: a near-minimal geometric route
#   through anything.
# * **Weighted A\*** — step cost $\sqrt{dr^2 + dc^2} + 40\,|H(n) - H(cur)|$ (eq. 14), cells at 1.0 blocked. It
#   penalises *changes* of passability, not passability itself. The Manhattan heuristic is inadmissible on an
#   8-connected grid, as the paper notes (compared below with the admissible octile heuristic).
# * **CHOMP** — 500 points from the straight line, gradient descent on smoothness (weight 5) plus terrain
#   ($20\,H\nabla H$), step 0.0005, 1000 iterations.
# * **STOMP** — 300 points, 20 smoothed noisy rollouts per iteration, cost-weighted update, 200 iterations.
# * **Straight line** — the geometric lower bound (23.33 m and 31.72 m on the paper's scenarios).

# %%
colors = {"weighted_astar": "C0", "astar": "0.6", "chomp": "C1", "stomp": "C2", "straight_line": "C3"}
fig, axes = plt.subplots(1, len(world.tests), figsize=(7 * len(world.tests), 6.5))
for ax, scen in zip(np.atleast_1d(axes), world.tests, strict=True):
    plot_map(scen.map, ax=ax)
    for run in runs[scen.name]:
        if run.plan is not None:
            ax.plot(run.plan.cells[:, 1], run.plan.cells[:, 0], color=colors[run.planner], lw=1.5,
                    label=run.planner, alpha=0.9)
    ax.plot(scen.waypoints[:, 1], scen.waypoints[:, 0], "o", color="yellow", mec="k", ms=7, label="waypoints")
    ax.set_title(f"Scenario {scen.name}: planned routes")
    ax.legend(fontsize=8, loc="lower right")
save_figure(fig, "03_planned_routes", fig_dir, note=world.note)
plt.show()

# %% [markdown]
# ## Executing the plans on the robot
#
# The tracker (`vinepaper.planners.tracking`) is pure pursuit with a 0.6 m lookahead and a speed profile capped by
# curvature ($\sqrt{a_{lat}/|\kappa|}$, 1.5 m/s²), by the MDP's safe speed $v_{safe} = 2(1 - T_{diff})$ and by a
# braking ramp; it turns on the spot when the path lies more than 1.2 rad off the heading, and inverts eq. (3)
# to command the four torques through the same `robot.step` the agents drive. Each plan is driven through the
# episode loop every agent is evaluated by (`vinepaper.experiments.baselines`): from the first waypoint, at rest,
# heading $\pi/2$, through every waypoint, its torques clipped and rounded as an agent's, ending where an agent's
# run would (the last waypoint, leaving the map, 2000 steps).

# %%
fig, axes = plt.subplots(1, len(world.tests), figsize=(7 * len(world.tests), 6.5))
for ax, scen in zip(np.atleast_1d(axes), world.tests, strict=True):
    plot_map(scen.map, ax=ax)
    for run in runs[scen.name]:
        if run.executed is not None:
            plot_trajectory(run.executed.states, ax=ax, color=colors[run.planner], lw=1.8,
                            label=f"{run.planner} executed ({run.executed.n_steps} steps)")
    ax.plot(scen.waypoints[:, 1], scen.waypoints[:, 0], "o", color="yellow", mec="k", ms=7)
    ax.set_title(f"Scenario {scen.name}: trajectories the robot drives")
    ax.legend(fontsize=8, loc="lower right")
save_figure(fig, "03_executed_routes", fig_dir, note=world.note + "; pure-pursuit tracker")
plt.show()

# %% [markdown]
# ## The metrics, geometric and executed
#
# Path length, average and maximum impassability (mean passability of the 5 x 5 window around the robot's cell,
# in %), steps, and the steps *in collision* by the MDP's rule (at least five hitbox cells at 1.0) — which the
# paper's metrics do not show but a robot would feel. A plan's geometric metrics sample the path every 0.05 m;
# executed metrics take one sample per control step, as for the learned agents.

# %%
table = pd.DataFrame([r.row() for scen_runs in runs.values() for r in scen_runs])
cols = ["scenario", "planner", "evaluations", "geo_path_length_m", "geo_avg_impassability_pct",
        "geo_max_impassability_pct", "geo_collision_steps", "exec_path_length_m", "exec_avg_impassability_pct",
        "exec_max_impassability_pct", "exec_n_steps", "exec_collision_steps", "exec_reached", "exec_end_reason"]
save_table(table[[c for c in cols if c in table]].round(4), "03_baselines_metrics", fig_dir, note=world.note)
# planning times are measurements: they live apart (figures/timings/), written only when asked to measure
if measure_timings:
    save_timings(table[["scenario", "planner", "runtime_s"]].round(4), "03_planner_runtime", fig_dir, note=world.note)
table.round(3)

# %% [markdown]
# ## Beside the paper's Table 1
#
# The paper's W-A* row is 26.91 m / 9.79 % / 33.62 % on Scenario 1 and 38.52 m / 15.81 % / 46.64 % on Scenario 2;
# the straight lines are 23.33 m and 31.72 m. **The test maps differ:** the paper's are hand-edited crops that
# were never published, and no crop of the aerial map reproduces its W-A* row (docs/model.md#test-crops). Ours are documented in
# `data/README.md`: Scenario 2's crop was *chosen* for being closest to the paper's W-A* row, so its agreement
# there is by construction; Scenario 1's crop is the one the authors' scripts name (one cell shifted), and its
# denser rows give W-A* a longer, more exposed route than the paper reports.

# %%
compare = []
for scen in world.tests:
    for run in runs[scen.name]:
        if run.planner not in ("weighted_astar", "straight_line") or run.geometric is None:
            continue
        for metric in ("path_length_m", "avg_impassability_pct", "max_impassability_pct"):
            ref = paper.paper_value(scen.name, metric, run.planner) if world.is_aerial else None
            if run.planner == "straight_line" and metric != "path_length_m":
                continue
            compare.append({"scenario": scen.name, "method": run.planner, "metric": metric,
                            "vinepaper": getattr(run.geometric, metric), "paper": ref})
compare = pd.DataFrame(compare)
compare["difference"] = compare["vinepaper"] - compare["paper"]
# four decimals, not three: Table 1 rounds these to two, and 23.3347 m rounded to 23.335 first reads 23.34 there
save_table(compare.round(4), "03_table1_baselines_vs_paper", fig_dir,
           note=world.note + "; the paper's test maps are not published, so the test crops differ")
compare.round(2)

# %% [markdown]
# ## What the paper's Manhattan heuristic costs
#
# With diagonal steps of cost $\sqrt 2$, the Manhattan distance overestimates, so W-A* may return a costlier
# route than the optimum — in exchange for expanding fewer nodes. The admissible octile heuristic finds the
# optimum of eq. (14).

# %%
from vinepaper.planners import plan_route, weighted_astar  # noqa: E402
from vinepaper.sim.metrics import path_length  # noqa: E402

rows = []
for scen in world.tests:
    for h in ("manhattan", "octile"):
        res = plan_route(weighted_astar, scen.map.grid, scen.waypoints, heuristic=h)
        rows.append({"scenario": scen.name, "heuristic": h, "cost (eq. 14)": res.cost, "expanded": res.n_expanded,
                     "path_length_m": path_length(res.points), "runtime_ms": 1e3 * res.runtime_s})
pd.DataFrame(rows).round(3)

# %% [markdown]
# ## What a query costs
#
# A trajectory optimiser pays for the whole route before the robot moves, and again when the map changes. We
# plan straight-line routes of growing length on the aerial map (legs of at most 10 m, as the scenarios'
# waypoints are spaced) and record each planner's wall time and cost evaluations (nodes expanded for W-A*,
# points x iterations (x rollouts) for CHOMP and STOMP). Beside them: the cost of a learned policy, which pays a
# fixed price per control step — measured here as one forward pass of a network of PPO's shape (407-256-256-4,
# untrained: the weights do not change the cost) times the control steps the route takes at 1.5 m/s.

# %%
grid = world.full_map.grid if world.is_aerial else world.tests[-1].map.grid
lengths = [L for L in sweep_lengths_m if world.is_aerial or L <= 10]
if measure_timings:
    sweep = pd.DataFrame(querycost.length_sweep(grid, lengths, seed=seed))
    step_cost = networks.policy_step_cost()
    sweep_note = world.note + f"; sweep seed {seed}; policy step {1e6 * step_cost:.1f} us"
    save_timings(sweep.round(5).assign(policy_step_s=step_cost), "03_query_cost", fig_dir, note=sweep_note)
else:  # the committed measurement (the machine it was measured on is in its note)
    sweep, sweep_note = load_timings("03_query_cost", fig_dir, FIGURES)
if sweep is None:
    print("no query-cost measurement here: run this notebook with measure_timings=True")
else:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for name, grp in sweep.groupby("planner"):
        axes[0].loglog(grp["route_m"], grp["runtime_s"], "o-", color=colors[name], label=name)
        axes[1].loglog(grp["route_m"], grp["evaluations"], "o-", color=colors[name], label=name)
    if "policy_step_s" in sweep:  # (a measurement that did not time the policy shows the planners only)
        step_cost = float(sweep["policy_step_s"].iloc[0])
        policy = pd.DataFrame({"route_m": sweep["route_m"].unique()})
        policy["runtime_s"] = np.ceil(policy["route_m"] / (1.5 * 0.05)) * step_cost
        axes[0].loglog(policy["route_m"], policy["runtime_s"], "k--",
                       label=f"policy: {1e6 * step_cost:.0f} µs x steps")
    axes[0].set_xlabel("route length (straight line) [m]")
    axes[0].set_ylabel("wall time per query [s]")
    axes[1].set_xlabel("route length (straight line) [m]")
    axes[1].set_ylabel("cost evaluations per query")
    for ax in axes:
        ax.legend(fontsize=8)
    axes[0].set_title("time before the robot can move (planners) vs. spread over the drive (policy)", fontsize=9)
    fig.text(0.005, -0.01, sweep_note, fontsize=6, color="0.35", ha="left", va="top")
    if measure_timings:
        save_figure(fig, "03_query_cost", fig_dir / "timings")
    plt.show()
    display(sweep.pivot_table(index="route_m", columns="planner", values="runtime_s").round(4))

# %% [markdown]
# ### Re-planning after a local map change
#
# A 1 m square of impassable ground appears half-way along the route of Scenario 2. A planner must re-solve —
# either the whole route or, at best, the legs near the change. The policy pays nothing extra: its next window
# simply shows the change.

# %%
scen = world.tests[-1]
if measure_timings:
    replan = pd.DataFrame(querycost.replanning_cost(scen.map.grid, scen.waypoints, seed=seed))
    save_timings(replan.round(5), "03_replanning_cost", fig_dir, note=world.note + f"; scenario {scen.name}")
else:
    replan, replan_note = load_timings("03_replanning_cost", fig_dir, FIGURES)
    print(replan_note or "no re-planning measurement here: run this notebook with measure_timings=True")
replan if replan is None else replan.round(4)

# %% [markdown]
# **Reading the numbers.** W-A* answers a query in milliseconds, far below CHOMP and STOMP, whose price is set by
# their fixed budgets (500 x 1000 and 300 x 20 x 200 cost evaluations per leg — the paper's "order of 10^6").
# Both optimisers grow linearly with the number of legs and must pay it all again after a map change; a policy's
# tens of microseconds per control step add up over a drive to about as much as W-A*'s one query, but are paid
# while driving and do not grow when the map changes. At the paper's step size CHOMP barely moves off the straight
# line (its objective falls by a few percent), so on the vineyard it cuts across rows, as the paper observes —
# the executed collision steps show what that costs a robot.
