"""The published policy on fresh training-route episodes (``docs/model.md#selection``).

Training evaluates its policy every ``eval_every`` steps on the training routes from start headings drawn from one
fixed seed, and publishes the best of those checkpoints: the best evaluation is the **selection score** that chose
it, an estimate biased upward by the choice. Here the published policy drives the same routes (both directions;
a ``general`` run: its periodic evaluation's 20 pool routes) from :data:`N_HEADINGS` start headings per route and
direction drawn from a stream of their own (:data:`FRESH_SEED`, never the periodic evaluation's), all episodes as one
batch of the episode loop stopping where the MDP ends them: episodes that played no part in choosing the policy.
A run's rows go to ``fresh.csv.gz``; notebook 06 sets their success beside the selection score.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vinepaper.experiments import evaluation
from vinepaper.sim import mdp

RESULT_FILE = "fresh.csv.gz"
N_HEADINGS = 8  # start headings per route and direction
FRESH_SEED = 31_000_017  # their stream (the periodic evaluation draws from 12345)
COLUMNS = ("segment", "route", "direction", "episode", "heading", "success", "end_reason", "n_steps", "max_steps")


def fresh_episodes(policy, task, params: mdp.MDPParams, *, n: int = N_HEADINGS, seed: int = 0) -> list[dict]:
    """``n`` episodes per route and direction of ``task``, from headings uniform in [-pi, pi) drawn from
    ``FRESH_SEED + seed``; one row per episode (:data:`COLUMNS`)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a whole number of episodes >= 1, got {n!r}")
    rng = np.random.default_rng(FRESH_SEED + seed)
    meta, chains, map_ids, thetas = [], [], [], []
    for k, seg in enumerate(task.segments):
        for r, (a, b) in enumerate(seg.routes_m):
            for direction, (start, goal) in (("forward", (a, b)), ("back", (b, a))):
                for e in range(n):
                    theta = float(rng.uniform(-np.pi, np.pi))
                    meta.append({"segment": seg.name, "route": r, "direction": direction, "episode": e,
                                 "heading": theta})
                    chains.append(np.stack([start, goal]))
                    map_ids.append(k)
                    thetas.append(theta)
    drives = evaluation.drive(policy, task.maps, map_ids, chains, theta0=np.array(thetas), params=params,
                              until="episode")
    return [{**m, "success": d.finished, "end_reason": d.end_reason, "n_steps": len(d.actions),
             "max_steps": params.max_steps} for m, d in zip(meta, drives, strict=True)]


def run_task(world, kind: str):
    """The routes a run of task ``kind`` was evaluated on during training: the paper's routes of ``world``, or
    (``"general"``) its pool's periodic-evaluation routes."""
    from vinepaper.sim.tasks import general_eval_task, make_task

    if kind == "paper":
        return world.task
    return general_eval_task(make_task(world.full_map if world.is_aerial else "synthetic", kind="general"))


def fresh_run(run, algo: str, *, map_source: str = "auto", n: int = N_HEADINGS, max_steps: int | None = None,
              device: str = "cpu", world=None, write: bool = True, log=print):
    """:func:`fresh_episodes` of one run's policy on its training routes (its profile's task and episode limit, or
    ``max_steps``); written atomically to ``<run>/fresh.csv.gz`` with provenance columns (unless ``write`` is
    False) and returned as a DataFrame."""
    import pandas as pd

    from vinepaper import paths
    from vinepaper.experiments.runtables import finish, run_policy
    from vinepaper.profiles import load_profile
    from vinepaper.sim.world import World

    _, policy = run_policy(run, algo, device)
    prof = load_profile(paths.RunId.of(run).profile)
    world = world or World(map_source)
    params = mdp.MDPParams(max_steps=max_steps if max_steps is not None else prof.max_steps)
    table = finish(pd.DataFrame(fresh_episodes(policy, run_task(world, prof.task), params, n=n), columns=list(COLUMNS)),
                   run, algo, "fresh", world, write=write)
    log(f"{Path(run).name}: {len(table)} fresh training-route episodes; success {100 * table['success'].mean():.1f} %")
    return table
