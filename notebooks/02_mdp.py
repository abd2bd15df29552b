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
# # 02 — The passability map and the navigation MDP
#
# Sec. 3.2 of the paper casts navigation as a continuous-control MDP: the robot observes a 20 x 20 window of
# a passability map and its own kinematic state, and commands four track torques. This notebook shows the map
# and the segments cut from it (Fig. 1), the local window and hitbox (Fig. 2), the reward's terms along a
# trajectory, and how random policies end their episodes.
#
# The MDP lives in `vinepaper.sim.mdp` as batched pure functions; `vinepaper.sim.env` wraps them as a gymnasium
# environment (`vinepaper/VineyardNav-v0`) and an SB3 `VecEnv`.

# %% tags=["parameters"]
map_source = "auto"  # "auto" (aerial if available, else synthetic), "aerial" or "synthetic"
figures_dir = None  # where figures and tables go (None: build/interactive/figures/, scratch; the pipeline: figures/)
seed = 0  # seeds the synthetic map (if used), the sample episode and the random policy
n_random_episodes = 300  # episodes of the random policy
n_robots = 64  # robots stepped together by the VecEnv

# %%
from collections import Counter

import matplotlib.pyplot as plt
import numpy as np

from vinepaper.agents import scripted
from vinepaper.agents.scripted import ScriptedAgent
from vinepaper.agents.vecenv import VineyardVecEnv
from vinepaper.analysis.plotting import (
    mark_segments,
    plot_counts,
    plot_map,
    plot_reward_terms,
    plot_trajectory,
    plot_window,
    save_figure,
    shade_region,
)
from vinepaper.experiments.evaluation import batch_episodes, task_episode
from vinepaper.paths import figures_out
from vinepaper.sim import mdp, terrain
from vinepaper.sim.benchmark import Split
from vinepaper.sim.world import World

world = World(map_source, seed=seed)
fig_dir = figures_out(figures_dir)
print(world, f"| figures go to {fig_dir}")
print(world.note)

# %% [markdown]
# ## The map (Fig. 1)
#
# The aerial passability map is a grayscale image at 0.1 m per pixel: passability = gray / 255 with MATLAB's
# `rgb2gray` weights, 1.0 (white) impassable, 0 (black) free. Five training routes live on two segments,
# A (121 x 121 cells) and B (101 x 101); the two held-out test scenarios on two more. The test crops are not
# published with the paper, so they are this project's choice (see `data/README.md`): Scenario 1 runs along
# horizontal rows, Scenario 2 mostly vertically. The black border is outside the surveyed field — it reads
# as perfectly passable, so no segment touches it. Tinted: the held-out region of vinepaper's scenario
# benchmark (notebook 07; a southern and an eastern band holding both test crops), which no training route of
# the `general` profile enters.

# %%
if world.is_aerial:
    fig, ax = plt.subplots(figsize=(12, 7))
    plot_map(world.full_map, ax=ax)
    boxes = {f"train {s.name}": (*s.map.offset, *s.map.shape) for s in world.task.segments}
    boxes.update({f"test {t.name}": (*t.map.offset, *t.map.shape) for t in world.tests})
    mark_segments(boxes, ax=ax, colors={"train A": "C0", "train B": "C0", "test 1": "C3", "test 2": "C3"})
    shade_region(Split().held_out(world.full_map.shape), ax=ax, label="held-out region (notebook 07's benchmark)")
    ax.set_title("Fig. 1 — vineyard passability map, 0.1 m/px; training (blue) and test (red) segments")
else:
    fig, axes = plt.subplots(1, len(world.task.segments), figsize=(10, 5))
    for ax, s in zip(axes, world.task.segments, strict=True):
        plot_map(s.map, ax=ax)
        ax.set_title(f"synthetic training segment {s.name}")
ax.set_xlabel("column (y / 0.1 m)")
ax.set_ylabel("row (x / 0.1 m)")
save_figure(fig, "fig1_map", fig_dir, note=world.note)
plt.show()

# %% [markdown]
# ### The segments and their routes
#
# Each panel shows one segment with its routes (training: start → goal; test: the waypoint sequence).

# %%
panels = [(f"train {s.name}", s.map, [r for r in s.routes]) for s in world.task.segments]
panels += [(f"test {t.name}", t.map, [t.waypoints]) for t in world.tests]
fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 4.2))
for ax, (name, seg_map, lines) in zip(np.atleast_1d(axes), panels, strict=True):
    plot_map(seg_map, ax=ax)
    for k, line in enumerate(lines):
        line = np.asarray(line)
        ax.plot(line[:, 1], line[:, 0], "o-", color=f"C{k}", ms=4, lw=1.2)
        ax.plot(line[0, 1], line[0, 0], "s", color=f"C{k}", ms=7)
    ax.set_title(f"{name} ({seg_map.shape[0]} x {seg_map.shape[1]})")
save_figure(fig, "02_segments_routes", fig_dir, note=world.note)
plt.show()

# %% [markdown]
# ## The local window and the hitbox (Fig. 2)
#
# The map enters the observation as a 20 x 20 window — 2 m square, in the **global** frame (it does not
# rotate with the robot) — sampled at offsets $k \cdot 0.1$ m, $k = -10 \dots 9$, from the robot, nearest cell,
# 1.0 off the map. The robot sits at window index (10, 10). The 5 x 5 block around it is the hitbox:
# its mean is the terrain difficulty $T_{diff}$ of eq. (13), and five or more cells at exactly 1.0 are a
# collision.

# %%
seg = world.task.segments[0]
start = seg.routes_m[0, 0]
win = terrain.local_window(seg.map, *start)
fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
plot_map(seg.map, ax=axes[0])
r, c = terrain.world_to_cell(*start)
mark_segments({"20 x 20 window": (int(r) - 10, int(c) - 10, 20, 20)}, ax=axes[0], colors={"20 x 20 window": "C1"})
axes[0].plot(c, r, "o", color="C3")
axes[0].set_title(f"(a) window cut from segment {seg.name}", fontsize=10)
plot_window(win, ax=axes[1])
hb = terrain.hitbox_of(win)
axes[1].set_title("(b) window; dashed: hitbox (T_diff = %.3f, %d cells at 1.0)" % (hb.mean(), (hb >= 1).sum()), fontsize=10)
save_figure(fig, "fig2_window_hitbox", fig_dir, note=world.note)
plt.show()

# %% [markdown]
# ## Observation, action, reward
#
# $o = [\sin\theta, \cos\theta, \sin e, \cos e, d/d_0, v/5, \omega/5, \mathrm{vec}(M)] \in \mathbb{R}^{407}$ with
# $e$ the heading error to the goal and $d_0$ the goal distance when the goal became active. The action is the
# torque vector, clipped to $[-10, 10]^4$ N m. The reward is
#
# $$R = r_{fin} + r_{progress} + r_{heading} - r_{speed}$$
#
# with $r_{progress} = 100 (d_{prev} - d)$ while $v < 3$ m/s, $r_{heading} = 1 - 6 (e/\pi)^2$,
# $r_{speed} = 5 (|v| - v_{safe})^2$ above $v_{safe} = 2 (1 - T_{diff})$, and $r_{fin} = +100$ at the goal
# ($d < 0.3$ m) or $-500$ on collision, leaving the map, entrapment or the step limit. Every term is reported
# in `info["rewards"]`.
#
# A sample trajectory: a map-blind proportional controller (`vinepaper.agents.scripted.heading_controller`) turns
# towards the goal and drives. It shows the terms at work — and why a controller must read the map.

# %%
controller = ScriptedAgent(scripted.heading_controller)
# 20 episodes, each drawn as the env's reset draws them (seeds seed, seed + 1, ...)
episodes = [task_episode(controller, world.task, np.random.default_rng(seed + k)) for k in range(20)]
ep, (seg_id, _, goal, _) = max(episodes, key=lambda e: len(e[0]))  # the longest: the most to look at
segment = world.task.segments[seg_id]
print(f"segment {segment.name}: {len(ep)} steps, return {ep.ret:.1f}, ended by {ep.end_reason}")
fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1, 1.6]})
plot_map(segment.map, ax=axes[0])
plot_trajectory(ep.states, ax=axes[0], color="C1", lw=2)
axes[0].plot(goal[1] / segment.map.resolution, goal[0] / segment.map.resolution, "*", color="C2", ms=14)
axes[0].set_title(f"heading controller on segment {segment.name}: {ep.end_reason}")
plot_reward_terms(ep.terms, ax=axes[1])
axes[1].set_title("reward terms per step (eqs. 9-12)")
save_figure(fig, "02_reward_terms", fig_dir, note=world.note + "; policy: heading controller")
plt.show()
{k: round(float(v.sum()), 2) for k, v in ep.terms.items() if k in mdp.REWARD_TERMS}

# %% [markdown]
# ## Random-policy episodes and how they end
#
# The VecEnv steps `n_robots` robots with one numpy call and resets them as SB3 expects. A uniformly random
# torque policy collides within a few dozen steps: the problem is not trivial. The map-blind heading
# controller reaches the goal on some routes and collides on most.

# %%
order = [r for r in mdp.REASONS if r != "none"]
results = {}
for name, policy in [("random torques", scripted.random_policy(np.random.default_rng(seed))),
                     ("heading controller", scripted.heading_controller)]:
    vec = VineyardVecEnv(n_robots, world.task, seed=seed)
    results[name] = batch_episodes(vec, policy, n_random_episodes)
fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
for k, (name, res) in enumerate(results.items()):
    plot_counts(res["counts"], ax=axes[k], order=order, color=f"C{k}")
    axes[k].set_title(f"{name}: end reasons of {n_random_episodes} episodes", fontsize=10)
    axes[k].tick_params(axis="x", labelrotation=30)
    axes[2].hist(res["returns"], bins=30, alpha=0.6, label=name, color=f"C{k}")
axes[2].set_xlabel("episode return")
axes[2].legend(fontsize=8)
save_figure(fig, "02_random_episodes", fig_dir, note=world.note + f"; {n_random_episodes} episodes, seed {seed}")
plt.show()
{name: dict(Counter(res["reasons"])) | {"mean return": round(float(res["returns"].mean()), 1),
                                       "mean length": round(float(res["lengths"].mean()), 1)}
 for name, res in results.items()}
