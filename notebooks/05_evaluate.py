# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 05 — Evaluating one trained agent on the held-out scenarios
#
# Sec. 4 of the paper ("Test scenarios and metrics"). One trained agent (algorithm, seed) drives both test
# scenarios by the protocol of the authors' code: start at the first waypoint facing pi/2 at rest, act greedily,
# switch to the next waypoint within 0.3 m (resetting the LSTM state), stop at the last waypoint or after 2000
# steps. Collisions are counted, not stopped at. The metrics are the functions the planners are measured with
# (`vinepaper.sim.metrics`). Then Fig. 3's rollouts: each leg on its own from a random heading.
#
# Everything is written beside the run (`evaluation.json`, one `.npz` trace per rollout) for notebook 06.

# %% tags=["parameters"]
algo = "ppo"  # sac, td3, ppo (or an ablation's name)
seed = 0  # the training seed of the run
profile = "smoke"  # the profile the run was trained under
map_source = "auto"  # auto, aerial or synthetic: the map the run was trained on
runs_dir = None  # where runs are (None: runs/)
figures_dir = None  # unused here (per-run figures go to the run directory); kept for the pipeline
n_per_leg = 1  # Fig. 3 rollouts per leg (random headings)
rollout_seed = 0  # seeds the Fig. 3 headings
device = "cpu"  # inference device

# %%
import matplotlib.pyplot as plt
import pandas as pd

from vinepaper.analysis.plotting import (
    AGENT_COLORS,
    plot_map,
    plot_series,
    plot_trajectory,
    plot_waypoints,
    save_figure,
)
from vinepaper.experiments.evaluation import evaluate_run
from vinepaper.experiments.training import TrainArgs, run_dir
from vinepaper.provenance import short
from vinepaper.sim.world import World

run = run_dir(TrainArgs(algo=algo, seed=seed, profile=profile, runs_dir=runs_dir))
world = World(map_source)
print(run, "|", world.note)

# %% [markdown]
# ## Roll out and measure

# %%
result, info = evaluate_run(run, algo, n_per_leg=n_per_leg, rollout_seed=rollout_seed, device=device,
                            profile=profile, seed=seed, world=world)
print(short(info["provenance"]), "| policy sha256", info["provenance"]["policy_sha256"][:12])
table = pd.DataFrame([ev.row() for ev in result["evaluations"]])
table

# %% [markdown]
# ## The executed routes, and Fig. 3's single-leg rollouts

# %%
color = AGENT_COLORS.get(algo, "C4")
fig, axes = plt.subplots(2, len(world.tests), figsize=(5 * len(world.tests), 9.5), squeeze=False)
for k, (sc, ev) in enumerate(zip(world.tests, result["evaluations"], strict=True)):
    for row, traces, title in ((0, [ev.trace], "test protocol"), (1, result["segments"][sc.name], "Fig. 3 legs")):
        ax = axes[row, k]
        plot_map(sc.map, ax=ax)
        for tr in traces:
            plot_trajectory(tr.states, ax=ax, color=color, lw=1.3)
        plot_waypoints(sc.waypoints, ax=ax)
        ax.set_title(f"scenario {sc.name}: {title} ({ev.trace.end_reason})" if row == 0 else
                     f"scenario {sc.name}: {title}", fontsize=10)
save_figure(fig, "evaluation", run, note=f"{algo}, seed {seed}, profile {profile}; {world.note}")
plt.show()

# %% [markdown]
# ## Speed and terrain along the test routes

# %%
fig, axes = plt.subplots(2, len(world.tests), figsize=(6 * len(world.tests), 5), squeeze=False, sharex="col")
for k, ev in enumerate(result["evaluations"]):
    t = range(1, len(ev.trace) + 1)
    plot_series(t, {"v": ev.trace.states[1:, 3]}, ylabel="forward speed [m/s]", ax=axes[0, k], color=color)
    plot_series(t, {"impassability": ev.trace.impassability[1:]}, ylabel="impassability [%]", ax=axes[1, k],
                color="0.3")
    axes[1, k].set_xlabel("control step")
    axes[0, k].set_xlabel("")
    axes[0, k].set_title(f"scenario {ev.scenario}")
save_figure(fig, "evaluation_speed", run, note=f"{algo}, seed {seed}, profile {profile}; {world.note}")
plt.show()
print(run / "evaluation.json")
