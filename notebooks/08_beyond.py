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
# # 08 — Beyond the paper: every controller on the benchmark, and can learning beat the classical pipeline?
#
# On the scenario benchmark of notebook 07, the classical pipeline (weighted A* + the pure-pursuit tracker)
# finishes every leg; the learned agents are faster but finish fewer legs and drive through worse ground. This
# notebook puts every controller in one table and one picture, the **Pareto view**: control steps per finished leg
# (x) against the average impassability on them (y), marker area the legs finished, one small marker per seed and a
# large one per controller (its median over seeds, ringed where no other controller is better on both axes with as
# many legs). Beside the agents (raw, and as the hybrid at the look-ahead chosen on the validation scenarios) stand
# the agent-free controllers: weighted A* followed by the **tracker** or by **MPPI** (a sampling model-predictive
# controller on the robot model the agents learn from, its settings chosen on the validation scenarios:
# `vinepaper controllers`).
#
# The target is a learned controller whose median over seeds **Pareto-dominates W-A* + tracker** on the aerial and
# synthetic scenarios and on the two tests: at least as many legs finished, no more average or peak impassability
# and collision steps, and fewer steps, each judged by a 95 % bootstrap interval over seeds and scenarios
# (`analysis.beyond`; a controller with one run gets its interval over scenarios).
# The extra column is a **BARN-style score** (success x optimal time / actual time clipped to 1–8 optimal times).

# %% tags=["parameters"]
profile = "smoke"  # the agents' profile (quick: the committed agents)
compare = None  # other profiles shown beside it, e.g. ["general"]; None: general and beyond where their tables are on this map
map_source = "auto"  # auto, aerial or synthetic
runs_dir = None  # where runs are (None: runs/<profile> if it holds evaluated runs, else the committed pretrained/)
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
algos = None  # None: every agent with evaluated runs
seeds = None  # None: each agent's evaluated seeds
apart = {}  # seeds reported apart from every table: those a setting was chosen on, e.g. {"td3_bc": [0]}
bootstrap_reps = 2000  # resamples of the intervals over seeds
drive_controllers = False  # True: drive MPPI now where its committed table does not apply (minutes, not seconds)
measure_timings = False  # True: write each controller's compute per control step to figures/timings/ (measurements)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display

from vinepaper.analysis import beyond, verdicts
from vinepaper.analysis import generalisation as gen
from vinepaper.analysis.plotting import plot_fallback_sweep, plot_pareto, save_figure
from vinepaper.analysis.tables import save_table, save_timings, to_markdown
from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import controllers, controllertables, fallback, runtables
from vinepaper.io import write_text
from vinepaper.paths import figures_out
from vinepaper.sim.world import World

world = World(map_source)
fig_dir = figures_out(figures_dir)
src = runtables.sources(profile, runs_dir, algos, seeds, apart=apart, compare=compare, map_source=map_source,
                        world_note=world.note)
note = src.note
print(src.found)

# %% [markdown]
# ## The legs
#
# Every run's benchmark legs (`<run>/benchmark.csv.gz`) and validation legs (`<run>/validation.csv.gz`, where each
# agent's look-ahead k is chosen), a path agent's legs with its fallback switch (`<run>/fallback.csv.gz`: the tracker
# takes over where the ground ahead is rough, at the threshold its validation legs chose), and the agent-free
# controllers' legs (the tracker driven now; MPPI from its committed table,
# `pretrained/controllers/mppi-benchmark.csv.gz`, where it applies to this map and benchmark).

# %%
scenarios = eb.scenarios_for(world)
kinds = [k for k in ("aerial", "synthetic", "test") if k in {s.kind for s in scenarios}]
legs = pd.concat([runtables.collect("benchmark", r, m, profile=p, map_source=map_source)
                  for p, (r, m) in src.runs.items()], ignore_index=True)
val = pd.concat([runtables.collect("validate", r, m, profile=p, map_source=map_source)
                 for p, (r, m) in src.runs.items()], ignore_index=True)
chosen = gen.choose_k(val)
switch_tables = fallback.tables(src.runs, map_source=map_source)  # validation and benchmark rows, read once
switched = fallback.benchmark_rows(switch_tables)
free = controllertables.collect(world, skip_missing=not drive_controllers)
free = free.assign(algo=free["controller"], seed=0, profile="planner")
shown = beyond.select(pd.concat([legs, switched, free], ignore_index=True), chosen)
shown = beyond.with_optimal(shown[shown["kind"].isin(kinds)], pd.DataFrame(eb.planner_rows(scenarios)))
seeds_table = beyond.per_seed(shown)
summary = beyond.summary(seeds_table, shown, reps=bootstrap_reps)
# compute per step is a measurement (the tracker is timed now): apart, in figures/timings/
timed = [c for c in summary.columns if c.startswith("ms_per_step")]
save_table(seeds_table.drop(columns=["ms_per_step"]), "beyond_per_seed", fig_dir, note=note)
save_table(summary.drop(columns=timed), "beyond_summary", fig_dir,
           note=note + "; medians over seeds with 95 % bootstrap intervals over seeds and scenarios")
if measure_timings:
    save_timings(summary[["method", "kind", "ms_per_step"]], "beyond_ms_per_step", fig_dir, note=note)

# %% [markdown]
# ## The Pareto view

# %%
fig, axes = plt.subplots(1, len(kinds), figsize=(5.6 * len(kinds) + 3.2, 5.2), squeeze=False)
for ax, kind in zip(axes[0], kinds, strict=True):
    plot_pareto(seeds_table, summary, kind, ax=ax, legend=ax is axes[0, -1])
    ax.set_title(gen.KIND_LABELS.get(kind, kind))
fig.suptitle("Every controller: steps against average impassability (area: legs finished; ringed: on the front)")
fig.tight_layout(rect=(0, 0, 1, 0.95))
save_figure(fig, "beyond_pareto", fig_dir, note=note)
plt.show()

# %% [markdown]
# ## Every controller, one table
#
# Medians over seeds (the agent-free controllers have one run each), per kind of scenario; compute per control step
# is planning plus inference (an agent) or the controller's own time, in ms on this machine.

# %%
table = beyond.display_table(summary)
save_table(table, "beyond_table", fig_dir, note=note + "; medians over seeds [95 % bootstrap interval]")
display(Markdown(to_markdown(table)))
display(summary[["method", "kind", "ms_per_step"]].pivot_table(index="method", columns="kind", values="ms_per_step",
                                                                sort=False).round(2))

# %% [markdown]
# ## The target: does a learned controller Pareto-dominate W-A* + tracker?
#
# Per controller and kind: holds where each of its intervals lies on the better side of the tracker's value, does
# not hold where one lies wholly on the worse side, cannot judge otherwise.

# %%
ref = gen.controller_label("tracker")
free_labels = {gen.controller_label(c) for c in controllers.CONTROLLERS}
learned = [m for m in summary["method"].unique() if m not in free_labels]
others = [m for m in (gen.controller_label(c) for c in controllers.CONTROLLERS if c != "tracker")
          if m in set(summary["method"])]
target = pd.DataFrame([{"method": m, **{k: verdicts.WORDS[beyond.dominates(summary, m, ref, k)] for k in kinds}}
                       for m in [*learned, *others]], columns=["method", *kinds])
save_table(target, "beyond_target", fig_dir, note=note + f"; Pareto dominance over {ref}, judged by intervals")
display(Markdown(to_markdown(target)))
write_text(fig_dir / "findings_beyond.md", f"# Beyond the paper: dominance over {ref}\n\n*{note}*\n\n"
           + to_markdown(target) + "\n")

# %% [markdown]
# ## The fallback switch: what its threshold trades
#
# A path agent with its fallback switch hands the robot to the tracker wherever the mean impassability over the
# look-ahead (`agents.fallback.DISTANCE` ahead of the robot) reaches the threshold. Over each run's validation legs,
# per candidate threshold: the legs finished, the collision steps per leg and the share of the steps the tracker
# drove; a star marks the threshold the validation legs chose, the one its benchmark legs above were driven at. The
# curves show what letting the agent drive more (a higher threshold) costs in legs and collisions, and how much of
# the driving is the tracker's at the chosen one.

# %%
sweep = beyond.fallback_sweep(switch_tables)
if sweep.empty:
    print("no fallback tables of path agents on this map")
else:
    save_table(sweep, "beyond_fallback_sweep", fig_dir, note=note + "; over each run's validation legs")
    fig = plot_fallback_sweep(sweep)
    save_figure(fig, "beyond_fallback_sweep", fig_dir, note=note)
    plt.show()
    display(sweep.round(2))
