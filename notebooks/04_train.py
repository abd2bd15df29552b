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
# # 04 — Training one agent for one seed
#
# Sec. 3.3 and 4 of the paper: SAC and TD3 with LSTM memory and a feed-forward PPO, trained per seed on the five
# training routes. This notebook trains one (algorithm, seed) under a profile — `smoke` (seconds), `quick`
# (a laptop, ~30 min) or `paper` (the paper's budgets) — by calling the same library function as
# `vinepaper train --algo ... --seed ... --profile ...`, then shows what the run wrote: its learning curve,
# how its episodes ended, and the periodic deterministic evaluation on the training routes.
#
# A run that was interrupted resumes from its last checkpoint when this notebook (or the command) is run again.

# %% tags=["parameters"]
algo = "ppo"  # ppo, sac, td3 (the paper's) or sac_ff, td3_ff, recurrent_ppo (ablations)
seed = 0  # one seed fixes the run
profile = "smoke"  # smoke (seconds: the default here, so a run by hand finishes while you watch), quick (the CLI's default, ~30 min), paper
map_source = "auto"  # auto (aerial if available, else synthetic), aerial or synthetic
n_envs = None  # parallel robots (None: the profile's)
device = "auto"  # auto (CUDA when present), cpu or cuda
runs_dir = None  # where runs go (None: runs/)
total_timesteps = None  # override the profile's budget (None: the profile's)
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
use_pretrained = False  # True: install the committed pretrained/<profile>/ policy where one exists, else train
progress_bar = True  # a progress bar with rate and ETA
hyper = None  # hyperparameter overrides over the profile's, checked, e.g. {"learning_rate": 1e-4}
threads = None  # CPU threads of this run (None: every core this process may use); the pipeline gives each its share

# %%
import json

import matplotlib.pyplot as plt
import pandas as pd

from vinepaper.agents import parameter_count
from vinepaper.analysis.plotting import plot_counts, save_figure
from vinepaper.analysis.results import read_episodes
from vinepaper.experiments.training import TrainArgs, train_or_install
from vinepaper.paths import RunId, figures_out

args = TrainArgs(algo=algo, seed=seed, profile=profile, map_source=map_source, n_envs=n_envs, device=device,
                 runs_dir=runs_dir, total_timesteps=total_timesteps, progress_bar=progress_bar, threads=threads,
                 hyper=hyper)
fig_dir = figures_out(figures_dir)
print(f"{algo}: {parameter_count(algo):,} trainable parameters (actor + critics); figures go to {fig_dir}")

# %% [markdown]
# ## Train
#
# The progress bar shows the rate and the time left. Everything the run produces goes to its run directory.
# With `use_pretrained`, the committed policy and logs of this (profile, algorithm, seed) are installed instead
# (weights only: a run resumed from them starts over; `vinepaper results --retrain` trains every run).

# %%
run = train_or_install(args, use_pretrained=use_pretrained)
config = json.loads((run / "config.json").read_text())
print(run)
print({k: config[k] for k in ("task", "n_envs", "total_timesteps", "total_episodes", "hyper")})

# %% [markdown]
# ## Learning curve
#
# Training return per episode (stochastic policy, with exploration), smoothed over 50 episodes, and the share of
# episodes that reached the goal; the dots are the deterministic evaluation on the training routes.

# %%
episodes = read_episodes(run)
evals = pd.read_csv(run / "eval.csv")
note = f"{algo}, seed {seed}, profile {profile}, {config['task']}"
fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
axes[0].plot(episodes["episode"], episodes["return"], ".", ms=2, alpha=0.3, color="C0")
axes[0].plot(episodes["episode"], episodes["return"].rolling(50, min_periods=1).mean(), color="C0")
axes[0].set_xlabel("episode")
axes[0].set_ylabel("training return")
axes[1].plot(episodes["episode"], episodes["success"].rolling(50, min_periods=1).mean(), label="training (50-ep.)")
axes[1].plot(evals["episodes"], evals["success_rate"], "o-", label="deterministic evaluation")
axes[1].set_xlabel("episode")
axes[1].set_ylabel("success rate")
axes[1].set_ylim(-0.02, 1.02)
axes[1].legend(fontsize=8)
plot_counts(episodes["end_reason"].value_counts().to_dict(), ax=axes[2],
            order=["goal", "collision", "off_map", "entrapment", "step_limit"])
axes[2].set_title("how training episodes ended", fontsize=10)
save_figure(fig, RunId(profile, algo, seed).figure_stem, fig_dir, note=note)
plt.show()
evals.tail()
