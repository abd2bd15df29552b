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
# # 07 — Beyond the paper's two crops: the scenario benchmark, agents that generalise, the hybrid controller
#
# The paper trains on five routes of two segments and tests on two crops, and names two remedies as future
# work: more varied training, and a global planner paired with the learned local controller. This notebook
# measures both on a benchmark built for the purpose (`vinepaper.sim.benchmark`, `data/benchmark.json`):
#
# * a **spatial split** of the aerial map: a held-out region (a southern and an eastern band) holding the paper's
#   test crops and every benchmark crop, and a training region holding segments A and B and everything the
#   `general` profile trains on;
# * **24 aerial crops** of 101 x 101 and 121 x 121 cells in the held-out region and **24 synthetic vineyards**
#   spanning row spacing, angle, gaps, clutter and texture, with 4–6 legs of 3–10 m each, along and across the
#   rows, every leg connected by weighted A*;
# * the **leg protocol**: each leg driven on its own like one leg of the paper's test protocol (at rest, heading
#   pi/2, greedy, 0.3 m acceptance, 1000 steps); a scenario succeeds when every leg is finished.
#
# Three controllers drive each leg: the agent on the raw waypoints (the paper's use), the **hybrid** (weighted A*
# plans the leg once, its path thinned to waypoints every k metres that the agent drives between), and, with no
# learning, weighted A* followed by the pure-pursuit tracker of notebook 03 or by **MPPI** (a sampling model-predictive
# controller on the same robot model, its settings chosen on the validation scenarios; `vinepaper controllers`).

# %% tags=["parameters"]
profile = "smoke"  # the paper-protocol agents' profile (quick: the committed agents)
compare = None  # other profiles shown beside it, e.g. ["general"]; None: general and beyond where their tables are on this map
map_source = "auto"  # auto, aerial or synthetic (without the aerial map only the synthetic benchmark runs)
runs_dir = None  # where runs are (None: runs/<profile> if it holds evaluated runs, else the committed pretrained/)
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
algos = None  # None: every agent with evaluated runs
seeds = None  # None: each agent's evaluated seeds
apart = {}  # seeds reported apart from every table: those a setting was chosen on, e.g. {"td3_bc": [0]}
bootstrap_reps = 2000  # resamples of the legs-finished intervals (scenarios and seeds)
n_failure_examples = 3  # failure pictures per mode
measure_timings = False  # True: write the planners' times of this run to figures/timings/ (measurements)
drive_controllers = False  # True: drive MPPI now where its committed table does not apply (minutes, not seconds)

# %%
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display

from vinepaper.analysis import ablations, benchmarkclaims, results
from vinepaper.analysis import generalisation as gen
from vinepaper.analysis.benchmarktables import legs_finished_summary, planners_per_scenario
from vinepaper.analysis.plotting import (
    mark_segments,
    plot_k_sweep,
    plot_legs_finished,
    plot_map,
    plot_scenario_gallery,
    save_figure,
    shade_region,
)
from vinepaper.analysis.tables import save_table, save_timings, to_markdown
from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import benchmarkrun, controllertables, runtables
from vinepaper.experiments.failurecases import failure_cases, plot_failure_cases
from vinepaper.io import write_text
from vinepaper.paths import figures_out
from vinepaper.sim import benchmark as bm
from vinepaper.sim.world import World

world = World(map_source)
fig_dir = figures_out(figures_dir)
src = runtables.sources(profile, runs_dir, algos, seeds, apart=apart, compare=compare, map_source=map_source,
                       world_note=world.note)
sources, seed_map, apart_seeds, found, note = src.runs, src.seed_map, src.apart, src.found, src.note
root = sources[profile][0]
scenarios = eb.scenarios_for(world)
bench = [s for s in scenarios if s.kind != "test"]
print(found)
print(note)
print(f"{len(bench)} benchmark scenarios ({sum(s.n_legs for s in bench)} legs) + the two test scenarios; "
      f"figures go to {fig_dir}")

# %% [markdown]
# ## The split and the benchmark (Fig. 1, extended)
#
# Tinted: the held-out region. Blue: the paper's training segments; red: its two test crops; orange: the 24
# benchmark crops (they share no cell with the test crops or the training region; where two benchmark crops
# overlap, `data/benchmark.json` states by how many cells).

# %%
spec = bm.read_spec()
split = bm.Split(**spec["split"])
if world.is_aerial:
    fig, ax = plt.subplots(figsize=(13, 7.5))
    plot_map(world.full_map, ax=ax)
    shade_region(split.held_out(world.full_map.shape), ax=ax, label="held-out region (tests, benchmark)")
    boxes, colors = gen.split_boxes(world.task.segments, world.tests, bench)
    mark_segments(boxes, ax=ax, colors=colors, lw=1.2)
    ax.set_title("Fig. 1 with the benchmark's split: training region (untinted) and held-out region (tinted)")
    save_figure(fig, "benchmark_split", fig_dir, note=note)
    plt.show()
else:
    print("the aerial map is not available: the aerial benchmark and the split are not shown")

# %% [markdown]
# ### A gallery of scenarios
#
# Each scenario's crop with its waypoints (numbered) and the legs weighted A* plans between them; the title says
# its rows' direction and the legs' kinds (a = along the rows, c = across, o = oblique, - = no dominant rows).

# %%
for kind in ("aerial", "synthetic"):
    group = [s for s in bench if s.kind == kind]
    if not group:
        continue
    legs_planned = [[eb.plan_leg(s.map.grid, a, b)[0] for a, b in zip(s.waypoints[:-1], s.waypoints[1:], strict=True)]
                    for s in group]
    fig = plot_scenario_gallery(group, legs_planned)
    fig.suptitle(f"The {kind} benchmark: waypoints and weighted A*'s legs (green)")
    save_figure(fig, f"benchmark_gallery_{kind}", fig_dir, note=note)
    plt.show()

# %% [markdown]
# ### The synthetic generator's parameters, and the planners per leg

# %%
synth = pd.DataFrame([{"scenario": s.name, **s.generator, "legs": s.n_legs} for s in bench if s.kind == "synthetic"])
save_table(synth, "benchmark_synthetic_parameters", fig_dir, note=note)
planners = pd.DataFrame(eb.planner_rows(scenarios))
per_scenario = planners_per_scenario(planners)
save_table(per_scenario.drop(columns="plan_ms"), "benchmark_planners", fig_dir, note=note)
if measure_timings:  # planning times are measurements: apart, in figures/timings/, only when asked
    save_timings(per_scenario[["kind", "scenario", "planner", "legs", "plan_ms"]], "benchmark_planners_ms", fig_dir,
                 note=note)
per_scenario.head(8)

# %% [markdown]
# ## Every agent on the whole benchmark and on the two tests
#
# Each run's legs come from `<run>/benchmark.csv.gz` (`vinepaper benchmark`, a pipeline step after the
# evaluation); a run without one, or with one driven on another map or benchmark, is driven now. Legs finished per agent, with 95 % bootstrap intervals that
# resample scenarios and seeds.

# %%
legs = pd.concat([benchmarkrun.collect(r, m, profile=p, map_source=map_source) for p, (r, m) in sources.items()],
                 ignore_index=True)
legs = legs[legs["kind"].isin({s.kind for s in scenarios})]
tracker = controllertables.collect(world, skip_missing=not drive_controllers)  # agent-free: W-A* + tracker, + MPPI
tracker = tracker[tracker["kind"].isin({s.kind for s in scenarios})].assign(algo=lambda d: d["controller"], seed=0,
                                                                            profile="planner")
finished = gen.legs_finished_table(legs, reps=bootstrap_reps)
raw = finished[finished["controller"] == "raw"]
shown = legs_finished_summary(finished, tracker, list(dict.fromkeys(s.kind for s in scenarios)), gen.controller_label)
per_seed = gen.per_seed_table(legs)
save_table(finished, "benchmark_legs_finished", fig_dir, note=note)
save_table(per_seed, "benchmark_legs_finished_per_seed", fig_dir, note=note)
save_table(shown, "benchmark_legs_finished_summary", fig_dir, note=note)
display(Markdown(to_markdown(shown)))

# %% [markdown]
# Seeds a setting was chosen on (the TD3 variant's sweep seed) are in none of these tables: their legs finished are
# here, apart.

# %%
if apart_seeds:
    legs_apart = benchmarkrun.collect(root, apart_seeds, profile=profile, map_source=map_source)
    legs_apart = legs_apart[legs_apart["kind"].isin({s.kind for s in scenarios})]
    shown_apart = gen.per_seed_table(legs_apart)
    save_table(shown_apart, "benchmark_seeds_apart", fig_dir,
               note=results.provenance(profile, apart_seeds, world.note) + "; seeds reported apart (a setting was "
               "chosen on them)")
    display(Markdown(to_markdown(shown_apart)))
else:
    print("no seeds reported apart in this profile")

# %%
fig, ax = plt.subplots(figsize=(10, 4.2))
plot_legs_finished(raw, labels=gen.KIND_LABELS, target=gen.TARGET_PCT, ax=ax)
ax.set_title("Legs finished by the agents on the raw waypoints (95 % bootstrap over scenarios and seeds)")
save_figure(fig, "benchmark_legs_finished", fig_dir, note=note)
plt.show()

# %% [markdown]
# Seeds differ more than agents: per seed, on the raw waypoints.

# %%
per_seed.pivot_table(index=["agent", "seed"], columns="kind", values="legs_finished_pct", sort=False)

# %% [markdown]
# ### Metrics against weighted A*
#
# Over the legs an agent finished: its path length as a multiple of weighted A*'s on the same leg, and the
# average and peak impassability beside W-A*'s (medians).

# %%
versus = gen.against_planner(legs[legs["controller"] == "raw"], planners)
save_table(versus, "benchmark_metrics_vs_wastar", fig_dir, note=note)
versus

# %% [markdown]
# ### How they fail
#
# A failed leg's last 200 steps say why: **pinned** (in collision most of the time), **left the crop**,
# **spinning** (more than two turns on the spot), **stalled** (moved under 0.5 m) or **wandering**. Below, the
# counts, then the first examples of each mode, driven again (a network's batched and single-robot matmuls can
# round differently in the last bit, so a picture may end a little differently from its table row).

# %%
modes = gen.failure_counts(legs)
save_table(modes, "benchmark_failures", fig_dir, note=note)
display(modes)
cases = failure_cases(legs, scenarios, sources, n_failure_examples)
if cases:
    fig = plot_failure_cases(cases, n_failure_examples)
    save_figure(fig, "benchmark_failure_cases", fig_dir, note=note)
    plt.show()

# %% [markdown]
# ## The hybrid controller: weighted A* plans, the agent drives
#
# The k sweep on the benchmark: legs finished against the waypoint spacing k, with the agent on the raw waypoints
# (k = leg length) and W-A* + the tracker as references. It is **post hoc**: the benchmark's best k is not a result.
# Each agent's k is chosen on the **validation scenarios** (`<run>/validation.csv.gz`, `vinepaper validate`: two
# aerial crops of the training region and sixteen synthetic vineyards that share nothing with the benchmark or the
# test crops, its seeds pooled, a tie to the larger k), and the benchmark is reported at that k. Then every
# controller side by side with its path length, impassability, control steps and compute per query (planning +
# inference, notebook 03's terms).

# %%
both = pd.concat([legs, tracker], ignore_index=True)
ctrl = gen.controller_table(both)
# compute per query is a measurement (the tracker's planning is timed now): apart, in figures/timings/
ms = ["plan_ms", "inference_ms", "compute_ms_per_query"]
save_table(ctrl.drop(columns=ms), "benchmark_hybrid", fig_dir, note=note)
if measure_timings:
    save_timings(ctrl[["agent", "controller", "k_m", *ms]], "benchmark_compute_ms", fig_dir, note=note)
fig, ax = plt.subplots(figsize=(8, 4.2))
plot_k_sweep(ctrl, ax=ax)
ax.set_title("The hybrid's k sweep on the benchmark, post hoc (dashed: the same agent on the raw waypoints)")
save_figure(fig, "benchmark_hybrid_k_sweep", fig_dir, note=note)
plt.show()
post_hoc = pd.concat([ctrl[ctrl["controller"] != "hybrid"], gen.best_k(ctrl)]).sort_values(["agent", "controller"])
save_table(post_hoc.drop(columns=ms), "benchmark_hybrid_best", fig_dir,
           note=note + "; POST HOC: each agent's hybrid at the k best on this benchmark (see benchmark_hybrid_chosen)")

# %%
val = pd.concat([runtables.collect("validate", r, m, profile=p, map_source=map_source) for p, (r, m) in sources.items()],
                ignore_index=True)
chosen = gen.choose_k(val)
chosen.insert(0, "agent", [gen.agent_name(a, p) for a, p in zip(chosen["algo"], chosen["profile"], strict=True)])
save_table(chosen, "validation_chosen_k", fig_dir, note=note + "; k chosen on the validation scenarios (sim.validation)")
at_k = gen.at_chosen_k(ctrl, chosen).sort_values(["agent", "controller"])
save_table(at_k.drop(columns=ms), "benchmark_hybrid_chosen", fig_dir,
           note=note + "; each agent's hybrid at the k chosen on the validation scenarios")
display(Markdown(to_markdown(chosen.drop(columns=["profile", "algo"]))))
display(Markdown(to_markdown(at_k.drop(columns=["profile", "algo", *ms]))))

# %% [markdown]
# ## The claims
#
# The benchmark's own claims, then the paper's open questions where both of their agents have evaluated runs (here
# or committed, whatever this notebook shows): does the LSTM memory help (recurrent SAC against the same agent with
# its memory removed; PPO with an LSTM against PPO), and does the look-ahead safe-speed reward lower the
# impassability driven through at no cost in legs
# (`analysis.ablations`: the difference's bootstrap interval over scenarios and each agent's seeds, against 0).

# %%
claims = benchmarkclaims.findings(finished, ctrl, per_seed, chosen=chosen, legs=legs)
open_questions = runtables.agents_legs(ablations.agents(), runs_dir=runs_dir, map_source=map_source)
claims += ablations.answers(open_questions, reps=bootstrap_reps)  # does memory help; the safe-speed reward
text = benchmarkclaims.findings_markdown(claims, note)
write_text(fig_dir / "findings_generalisation.md", text)
display(Markdown(text))
