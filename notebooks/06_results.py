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
# # 06 — Results: Table 1, Figs. 3–6, and the statistics the paper did not run
#
# Sec. 5 of the paper, from every run of one profile: each agent's evaluation on the two test scenarios
# (notebook 05), its training log (notebook 04) and the classical baselines (notebook 03). The test crops are
# vinepaper's own choice (the paper's test maps are unpublished; see `data/README.md`), so the numbers beside the
# paper's compare behaviour, not values.

# %% tags=["parameters"]
profile = "smoke"  # the profile whose runs are summarised
map_source = "auto"  # auto, aerial or synthetic: the map the runs were trained and evaluated on
runs_dir = None  # where runs are (None: runs/ if it holds evaluated runs of the profile, else the committed pretrained/)
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
baselines_table = None  # notebook 03's Table 1 rows (W-A*, straight); None: figures_dir's, else the committed one
algos = None  # the agents, e.g. ["sac", "td3", "ppo"] (the paper's order); None: every agent with evaluated runs
seeds = None  # None: each agent's evaluated seeds; a list for every agent, or {"sac": [0, 1], ...} per agent
bootstrap_reps = 2000  # stratified bootstrap resamples (rliable)
max_lag = 60  # [steps] of the lagged speed/impassability correlation
animate = True  # write and show one GIF per agent (first seed, scenario 1)
beside = []  # agents of other profiles' committed runs shown beside, e.g. ["ppo@paper"]: PPO at the paper's protocol
apart = {}  # seeds reported apart from every table: those a setting was chosen on, e.g. {"td3_bc": [0]}

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import Image, Markdown, display

from vinepaper.analysis import ablations, figures, results
from vinepaper.analysis.plotting import (
    AGENT_COLORS,
    agent_label,
    plot_eval_success,
    plot_map,
    plot_series,
    plot_training_curves,
    plot_trajectory,
    plot_waypoints,
    save_figure,
)
from vinepaper.analysis.plotting import animate as write_gif
from vinepaper.analysis.tables import save_table, to_markdown
from vinepaper.experiments import runtables
from vinepaper.paths import FIGURES, PRETRAINED, figures_out
from vinepaper.profiles import load_profile
from vinepaper.sim import trace
from vinepaper.sim.world import World

prof = load_profile(profile)
root, seed_map, found = results.discover(profile, runs_dir, algos, seeds, beside)  # beside: other profiles' agents
seed_map, apart_seeds, apart_note = results.set_apart(seed_map, apart)  # chosen on: not judged by
found += f"; {apart_note}" if apart_note else ""
agents = list(seed_map)
fig_dir = figures_out(figures_dir)
baselines_csv = baselines_table or next(p for p in (fig_dir / "03_table1_baselines_vs_paper.csv",
                                                   FIGURES / "03_table1_baselines_vs_paper.csv") if p.exists())
world = World(map_source)
note = results.provenance(profile, seed_map, world.note)
df = results.collect(root, agents, seed_map)
print(found)
print(f"figures go to {fig_dir}; baselines from {baselines_csv}")
print(note)
print(f"{len(df)} evaluations: " + ", ".join(f"{agent_label(a)} {len(v)} seeds" for a, v in seed_map.items())
      + f" x {df['scenario'].nunique()} scenarios")

# %% [markdown]
# ## Table 1
#
# Each scenario opens with two rows over **every** seed: how many finished the route, and how many finished it
# without a step in collision, with 95 % Wilson intervals. Below them, medians over seeds with the interquartile
# range in brackets; W-A* and the straight line from notebook 03; the paper's values beside each. Only the seeds
# that reached every waypoint within 2000 steps count in these: a rollout that stalls or spins has a path length
# and an impassability over what it drove, but that is not a route. A cell says `(k/n finished)` when some seeds
# did not finish and `not finished` when none did.

# %%
t1 = results.table1(df, results.baseline_values(baselines_csv), agents)
shown = results.table1_display(t1, agents, df=df).fillna("")
save_table(t1, "table1_numbers", fig_dir, note=note)
save_table(shown, "table1", fig_dir, note=note)
display(Markdown(to_markdown(shown)))

# %%
completed = results.success_table(df, agents)
save_table(completed, "table1_completion", fig_dir, note=note)
completed

# %% [markdown]
# ## How much is the choice of test crops?
#
# The paper's test maps were never published; vinepaper chose its two crops (`data/README.md`). Here every method
# drives 20 alternative crops per scenario — the same size and waypoints (so the straight line is the paper's
# exactly), elsewhere in the aerial map's held-out region, under the rules the chosen crops were picked by
# (`vinepaper.sim.crops`) — and each box shows the spread over crops (an agent's value on a crop: the median over
# its seeds that finished there). The diamond is vinepaper's chosen crop (Table 1), the star the paper's number;
# the table gives the percentile at which each falls among the alternative crops.

# %%
from vinepaper.analysis import crops as crop_stats
from vinepaper.experiments import crops as crop_runs

crop_rows = crop_stats.collect(root, agents, seed_map)
if len(crop_rows) and world.is_aerial:
    sets = crop_runs.crop_sets(world, n=int(crop_rows.groupby(["algo", "seed", "scenario"]).size().max()))
    per_crop = crop_stats.per_crop(crop_rows, crop_runs.planner_rows(sets))
    chosen, paper_at = crop_stats.reference_values(t1, [*agents, "weighted_astar", "straight_line"])
    crop_summary = crop_stats.summary(per_crop, chosen, paper_at)
    save_table(per_crop, "crops_per_crop", fig_dir, note=note)
    save_table(crop_summary.round(3), "crops_sensitivity", fig_dir, note=note)
    fig = crop_stats.plot(per_crop, crop_summary, order=[*agents, "weighted_astar"])
    save_figure(fig, "crops_sensitivity", fig_dir, note=note)
    plt.show()
    display(Markdown(to_markdown(crop_summary[["method", "scenario", "metric", "crops_with_a_finish", "median", "p5",
                                               "p95", "chosen_crop", "chosen_percentile", "paper",
                                               "paper_percentile"]].round(2))))
else:
    print("no alternative-crop rollouts here (they need the aerial map; vinepaper crops, or the pipeline, writes them)")

# %% [markdown]
# ### Seeds reported apart
#
# A setting chosen on a seed is judged on the others: the labelled TD3 variant's settings were chosen in a sweep
# on seed 0 (`docs/model.md#exploration`), so Table 1 and every statistic here count its seeds 1–9, and seed 0's
# test outcome is shown on its own.

# %%
if any(apart_seeds.values()):
    df_apart = results.collect(root, list(apart_seeds), apart_seeds)
    shown_apart = df_apart[["algo", "seed", "scenario", "success", "end_reason", "n_steps", "path_length_m",
                            "avg_impassability_pct", "max_impassability_pct", "collision_steps"]]
    save_table(shown_apart, "table1_seeds_apart", fig_dir, note=note)
    display(Markdown(to_markdown(shown_apart)))
else:
    print("no seeds reported apart in this profile")

# %% [markdown]
# ## The perturbed-rollout protocol: how much of a cell is one chaotic rollout
#
# Table 1 rests on one deterministic closed-loop rollout per seed and scenario (the paper's protocol, above). A
# closed loop is chaotic, so here each seed drives each test scenario K times (the profile's `perturbed_rollouts`:
# 32 at `quick`) from the nominal start perturbed
# far below anything a robot could control (heading within ±0.5°, position within ±1 cm, seeded;
# `vinepaper.experiments.perturbed`). Per seed: the share of its rollouts that finish and the mean of each metric
# over its finished ones; below, over seeds: the mean finish rate with a 95 % bootstrap interval over seeds, each
# metric's median over seeds [IQR], and the typical spread of the steps among one seed's rollouts. The nominal
# column repeats the paper protocol's seeds finished.

# %%
from vinepaper.analysis import perturbed as pert

rolls = pert.collect(root, agents, seed_map)
if len(rolls):
    per_seed = pert.per_seed(rolls)
    over = pert.over_seeds(per_seed, df, reps=bootstrap_reps)
    save_table(per_seed, "perturbed_per_seed", fig_dir, note=note)
    save_table(pert.display_table(over), "perturbed_table1", fig_dir, note=note)
    display(Markdown(to_markdown(pert.display_table(over))))
    fig = pert.plot_finished(per_seed, over, df, [a for a in agents if a in set(per_seed["algo"])])
    save_figure(fig, "perturbed_finished", fig_dir, note=note)
    plt.show()
else:
    print("no perturbed rollouts here (vinepaper perturb, or the pipeline's perturb step, writes them)")

# %% [markdown]
# ## Fig. 3 — executed trajectories
#
# Randomised-start single-leg rollouts (every seed, thin lines), shown for route shape, as in the paper.

# %%
for sc in world.tests:
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    plot_map(sc.map, ax=ax)
    for algo in agents:
        for s in seed_map[algo]:
            for f in trace.segment_paths(results.run_path(root, algo, s), sc.name):
                tr = trace.load_trace(f)
                plot_trajectory(tr.states, ax=ax, color=AGENT_COLORS.get(algo), lw=0.9, alpha=0.7)
        ax.plot([], [], color=AGENT_COLORS.get(algo), label=agent_label(algo))
    plot_waypoints(sc.waypoints, ax=ax)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"Fig. 3: single-leg rollouts, scenario {sc.name}")
    save_figure(fig, f"fig3_trajectories_scenario{sc.name}", fig_dir, note=note)
    plt.show()

# %% [markdown]
# ## Fig. 4 — forward speed and impassability
#
# Along each agent's test-protocol rollout (first seed). Section 5.2 asks whether speed drops on difficult ground:
# the zero-lag correlation and the most negative correlation at a positive lag (speed following terrain).

# %%
all_traces = {(a, s, sc.name): trace.load_trace(trace.trace_path(results.run_path(root, a, s), sc.name))
              for a in agents for s in seed_map[a] for sc in world.tests}
first = {a: seed_map[a][0] for a in agents}
traces = {(a, sc.name): all_traces[(a, first[a], sc.name)] for a in agents for sc in world.tests}
fig, axes = plt.subplots(2, len(world.tests), figsize=(7 * len(world.tests), 6), squeeze=False, sharex="col")
for k, sc in enumerate(world.tests):
    for algo in agents:
        tr = traces[(algo, sc.name)]
        t = np.arange(1, len(tr) + 1)
        plot_series(t, {agent_label(algo): tr.states[1:, 3]}, ylabel="forward speed [m/s]", ax=axes[0, k],
                    color=AGENT_COLORS.get(algo), lw=1)
        plot_series(t, {agent_label(algo): tr.impassability[1:]}, ylabel="impassability [%]", ax=axes[1, k],
                    color=AGENT_COLORS.get(algo), lw=1)
    axes[0, k].legend(fontsize=8)
    axes[0, k].set_xlabel("")
    axes[0, k].set_title(f"scenario {sc.name} (first seed of each agent)")
    axes[1, k].set_xlabel("control step")
save_figure(fig, "fig4_speed_impassability", fig_dir, note=note)
plt.show()
speed = results.speed_terrain_summary(traces, max_lag)
save_table(speed, "fig4_speed_terrain_correlation", fig_dir, note=note)

fig, axes = plt.subplots(1, len(world.tests), figsize=(6 * len(world.tests), 3.2), squeeze=False)
for k, sc in enumerate(world.tests):
    for algo in agents:
        tr = traces[(algo, sc.name)]
        lags, r = results.lagged_correlation(tr.states[1:, 3], tr.impassability[1:], max_lag)
        axes[0, k].plot(lags, r, color=AGENT_COLORS.get(algo), label=agent_label(algo))
    axes[0, k].axhline(0, color="0.5", lw=0.7)
    axes[0, k].axvline(0, color="0.5", lw=0.7, ls=":")
    axes[0, k].set_xlabel("lag [steps] (> 0: speed follows impassability)")
    axes[0, k].set_ylabel("correlation")
    axes[0, k].set_title(f"scenario {sc.name}")
    axes[0, k].legend(fontsize=8)
save_figure(fig, "fig4_lagged_correlation", fig_dir, note=note)
plt.show()
speed

# %% [markdown]
# ## Torques: how each agent drives
#
# Not in the paper; it explains what Table 1 cannot. Per test rollout (every seed): the share of control steps
# with at least one track torque at the env's ±10 N m clip, the mean |torque|, and the signed mean per track
# (front-left, front-right, rear-left, rear-right). A policy that has saturated drives at the clip on nearly
# every step; opposite left and right means are a spin in place.

# %%
torques = results.torque_summary(all_traces)  # every seed's test rollouts, loaded for Fig. 4 above
save_table(torques, "torques", fig_dir, note=note)
save_table(results.torque_use_summary(torques), "torques_summary", fig_dir, note=note)
torques.groupby(["algo", "scenario"])[["at_limit_pct", "mean_abs_torque", "mean_torque_fl", "mean_torque_fr",
                                       "mean_torque_rl", "mean_torque_rr"]].median().round(2)

# %% [markdown]
# ## Fig. 5 — each metric over seeds
#
# Box plots over the seeds that finished the scenario (as Table 1), every finished seed a point; the tick label
# says how many of the agent's seeds finished.

# %%
fig = figures.fig5_metrics_over_seeds(df, agents, results.baseline_values(baselines_csv))
save_figure(fig, "fig5_metrics_over_seeds", fig_dir, note=note)
plt.show()

# %% [markdown]
# ## Fig. 6 — training reward against the episode budget
#
# Mean training return over seeds (band: min to max over seeds) against percent of each algorithm's episode
# budget (the profile's where it sets one in episodes, else each run's own episode count).

# %%
budgets = {a: load_profile(results.split_agent(a)[1] or profile).budget(results.split_agent(a)[0]).total_episodes
           for a in agents}
_, curves = results.training_curves(root, agents, seed_map, budgets=budgets)
fig, axes = plt.subplots(1, 2, figsize=(13, 4))
plot_training_curves(curves, ax=axes[0])
axes[0].set_title("full range")
plot_training_curves(curves, ax=axes[1], ylim=(-800, 1100))
axes[1].set_title("detail")
save_figure(fig, "fig6_training_curves", fig_dir, note=note)
plt.show()

# %% [markdown]
# ## Learning on the training routes
#
# The periodic deterministic evaluation every run makes on the five training routes (both directions). The
# policy each run keeps for the test scenarios is its best one here (selected on training routes only). That
# best value is therefore a **selection score**, not a measure of performance: it is the maximum over the very
# episodes that chose the checkpoint, biased upward. The test scenarios, the perturbed protocol and the benchmark,
# which played no part in the choice, report performance.

# %%
evals = results.eval_curves(root, agents, seed_map)
fig, ax = plt.subplots(figsize=(8, 4))
plot_eval_success(evals, ax=ax)
save_figure(fig, "learning_success_training_routes", fig_dir, note=note)
plt.show()
learned = results.training_success_table(evals)
save_table(learned, "learning_success_training_routes", fig_dir, note=note)
save_table(results.learning_summary(learned), "learning_success_summary", fig_dir, note=note)
learned

# %% [markdown]
# ### The published policy on fresh episodes
#
# Each run's published policy drives its training routes again from eight start headings per route and direction
# drawn apart from the periodic evaluation's (`<run>/fresh.csv.gz`, `vinepaper fresh`): the same routes, episodes
# that played no part in choosing it. Its success there, beside the selection score that chose it, measures how
# much of that score was the choice.

# %%
fresh_rows = runtables.collect("fresh", root, seed_map, profile=profile, map_source=map_source)
fresh = results.fresh_table(learned, fresh_rows)
save_table(fresh, "learning_fresh_episodes", fig_dir, note=note + "; fresh training-route episodes (experiments.fresh)")
fresh_summary = results.fresh_summary(fresh)
save_table(fresh_summary, "learning_fresh_summary", fig_dir, note=note + "; fresh training-route episodes")
display(Markdown(to_markdown(fresh_summary)))

# %% [markdown]
# ### The open questions' agents side by side
#
# The agents the open questions compare on the benchmark (notebook 07, `analysis.ablations`): recurrent SAC, SAC
# with its memory removed and SAC trained with the look-ahead safe-speed reward; PPO and PPO with an LSTM. Here,
# from their committed runs (`pretrained/`), the same measures as above: Table 1 on the test scenarios, with
# every seed's completion and its 95 % Wilson interval, and the success on the training routes.

# %%
side = {a: s for a in ablations.side_by_side() if (s := results.evaluated(PRETRAINED / ablations.PROFILE, a))}
if side:
    side_root = PRETRAINED / ablations.PROFILE
    side_df = results.collect(side_root, list(side), side)
    side_note = results.provenance(ablations.PROFILE, side, world.note) + "; the committed runs (pretrained/)"
    side_t1 = results.table1_display(results.table1(side_df, results.baseline_values(baselines_csv), list(side)),
                                     list(side), df=side_df).fillna("")
    save_table(side_t1, "table1_ablations", fig_dir, note=side_note)
    side_learned = results.learning_summary(results.training_success_table(
        results.eval_curves(side_root, list(side), side)))
    save_table(side_learned, "learning_success_ablations", fig_dir, note=side_note)
    display(Markdown(to_markdown(side_t1)), Markdown(to_markdown(side_learned)))
else:
    print("no committed runs of the open questions' agents")

# %% [markdown]
# ## What the paper did not do: IQM, bootstrap intervals, probability of improvement
#
# rliable's estimators over the `(seeds, scenarios)` score matrix of each metric (lower is better for all of
# them): the interquartile mean with a 95 % stratified bootstrap interval, and the probability that a run of
# one agent beats a run of another on a scenario. The full per-seed score matrix is saved as `scores.csv`.
# Unlike Table 1 every run counts here, finished or not (the estimators need the full matrix), so an agent that
# does not finish is scored on what it drove: read these beside the completion table.

# %%
results.save_scores(Path(fig_dir) / "scores.csv", df)
iqm_table, poi_table = results.statistics_tables(df, agents, reps=bootstrap_reps)
save_table(iqm_table, "stats_iqm", fig_dir, note=note)
save_table(poi_table, "stats_probability_of_improvement", fig_dir, note=note)

fig = figures.iqm_summary(iqm_table)
save_figure(fig, "stats_iqm", fig_dir, note=note)
plt.show()
poi_table.pivot_table(index=["metric", "x"], columns="y", values="p") if len(poi_table) else poi_table  # one agent: none

# %% [markdown]
# ## Animations
#
# One rollout per agent (first seed, scenario 1, test protocol): the robot on the map with its local window
# and the active waypoint, from the env's `rgb_array` renderer.

# %%
if animate:
    sc = world.tests[0]
    wps = sc.waypoints_m
    for algo in agents:
        tr = traces[(algo, sc.name)]
        goals = wps[np.concatenate([[1], tr.waypoint])]
        name = f"anim_{algo.replace('@', '_')}_scenario{sc.name}.gif"
        gif = write_gif(sc.map.grid, tr.states, goals, Path(fig_dir) / name, every=4)
        print(agent_label(algo), gif)
        display(Image(filename=str(gif)))

# %% [markdown]
# ## The paper's findings, checked here
#
# Each of Sec. 5's claims, tested on this reproduction's Table 1 medians (finished runs only), with one of four
# verdicts: **holds**; **partial** (it holds for every agent that can be judged, and some cannot: they are named);
# **does not hold**; **cannot judge** (a value the claim needs is missing, for example a ranking that includes an
# agent with no finished run).

# %%
paper_agents = [a for a in agents if a in results.AGENTS]  # the claims are about the paper's three agents
claims = pd.DataFrame(results.findings(t1, completed, speed, paper_agents))
save_table(claims, "findings", fig_dir, note=note)
display(Markdown(to_markdown(claims)))

# %% [markdown]
# The paper-faithful TD3 rarely finishes a route at the quick budget, so the claims that rank or compare TD3 are
# judged once more with vinepaper's labelled variant, TD3 (demonstrations + BC), standing in for it
# (`results.stand_in`; its departures from the paper's settings are in `docs/model.md`).

# %%
if "td3_bc" in agents and {"sac", "ppo"} <= set(agents):
    t1_v, steps_v = results.stand_in(t1, completed)
    claims_v = pd.DataFrame(results.findings(t1_v, steps_v, speed, ["sac", "td3", "ppo"]))
    save_table(claims_v, "findings_td3_variant", fig_dir,
               note=note + "; TD3 = TD3 (demonstrations + BC), vinepaper's labelled variant")
    display(Markdown(to_markdown(claims_v)))
else:
    print("no td3_bc runs here: the variant's check of the claims is skipped")
