"""Free choices made on validation data (``docs/model.md#validation``): every run's policy drives every leg of the
validation scenarios (:func:`vinepaper.sim.validation.validation_scenarios`) by the benchmark's leg protocol, on the
raw waypoints and under the hybrid at each ``k`` of :data:`vinepaper.experiments.benchmark.K_SWEEP`. A run's rows go
to ``validation.csv.gz`` beside its ``benchmark.csv.gz``. :func:`choose_k` picks each agent's look-ahead from them
(its seeds pooled); notebook 07 reports the benchmark at that ``k``, so the benchmark plays no part in choosing it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vinepaper.experiments import benchmark as eb

RESULT_FILE = "validation.csv.gz"
CONTROLLERS = ("raw", "hybrid")  # the hybrid once per k of K_SWEEP
#: Every column :func:`validation_run` writes that ``vinepaper verify`` compares (the measured times are not).
COLUMNS = ("controller", "k_m", "scenario", "kind", "leg", "leg_kind", "finished", "end_reason", "failure",
           "path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps", "collision_steps",
           "n_waypoints")


def scenarios_for(world) -> list:
    """The validation scenarios of ``world``: two aerial crops of the training region and sixteen synthetic
    vineyards with the aerial map, the same sixteen vineyards without it."""
    from vinepaper.sim.validation import validation_scenarios

    return validation_scenarios(world.full_map if world.is_aerial else None)


def validation_run(run, algo: str, *, map_source: str = "auto", device: str = "cpu", world=None, scenarios=None,
                   write: bool = True, log=print):
    """Every validation leg driven by the run's policy under :data:`CONTROLLERS`; written atomically to
    ``<run>/validation.csv.gz`` with provenance columns (unless ``write`` is False) and returned as a DataFrame."""
    import pandas as pd

    from vinepaper import paths, provenance
    from vinepaper.agents import load_policy
    from vinepaper.experiments.steps import input_hashes
    from vinepaper.io import atomic_write
    from vinepaper.sim.world import World

    run = Path(run)
    policy_file = run / paths.POLICY_FILE
    if not policy_file.exists():
        raise FileNotFoundError(f"{run} has no {paths.POLICY_FILE}: train it first (vinepaper train ...)")
    world = world or World(map_source)
    scenarios = scenarios_for(world) if scenarios is None else scenarios
    policy = load_policy(algo, policy_file, device=device)
    table = pd.DataFrame(eb.benchmark_policy(policy, scenarios, controllers=CONTROLLERS))
    rid = paths.RunId.of(run)
    st = provenance.stamp(profile=rid.profile, map_name=world.map_name, map_sha256=world.map_sha256,
                          policy=policy_file, inputs=input_hashes("validate", policy_file))
    for i, (key, value) in enumerate((("algo", algo), ("seed", rid.seed), ("profile", rid.profile),
                                      ("map", world.map_name))):
        table.insert(i, key, value)
    for key, value in (("commit", st["commit"]), ("dirty", st["dirty"]), ("map_sha256", st["map_sha256"]),
                       ("policy_sha256", st["policy_sha256"]), ("versions", json.dumps(st["versions"], sort_keys=True)),
                       ("inputs", json.dumps(st["inputs"], sort_keys=True))):
        table[key] = value
    if write:
        atomic_write(run / RESULT_FILE, lambda tmp: table.to_csv(tmp, index=False, compression={"method": "gzip",
                                                                                                  "mtime": 0}))
    done = (table.assign(k=table["k_m"].fillna(0)).groupby(["controller", "k"])["finished"].mean().mul(100)
            .round(1).to_dict())
    log(f"{run.name}: {len(scenarios)} validation scenarios, {len(table)} legs driven; legs finished (%): "
        + ", ".join(f"{c}{'' if c == 'raw' else f' k={k:g}'} {v}" for (c, k), v in done.items()))
    return table


def choose_k(table) -> pd.DataFrame:  # noqa: F821
    """Per agent (``profile``, ``algo``), the hybrid's ``k`` that finishes the most validation legs, its seeds
    pooled; a tie goes to the larger ``k`` (fewer waypoints to plan and switch). Columns: ``profile``, ``algo``,
    ``k_m``, ``legs_finished_pct`` (on validation), ``legs``, ``seeds``, ``tied`` (the other ``k`` that finished as
    many, "" when none)."""
    import pandas as pd

    hyb = table[table["controller"] == "hybrid"]
    if hyb.empty:
        raise ValueError("no hybrid legs in the validation table: drive them with vinepaper validate")
    rows = []
    for (profile, algo), g in hyb.groupby(["profile", "algo"], sort=False):
        per_k = g.groupby("k_m").agg(finished=("finished", "sum"), legs=("finished", "size"))
        best = per_k["finished"].max()
        ks = sorted(per_k.index[per_k["finished"] == best], reverse=True)
        k = float(ks[0])
        rows.append({"profile": profile, "algo": algo, "k_m": k,
                     "legs_finished_pct": round(100.0 * best / per_k.loc[k, "legs"], 2),
                     "legs": int(per_k.loc[k, "legs"]), "seeds": int(g["seed"].nunique()),
                     "tied": "/".join(f"{v:g}" for v in ks[1:])})
    return pd.DataFrame(rows, columns=["profile", "algo", "k_m", "legs_finished_pct", "legs", "seeds", "tied"])


def at_chosen_k(controllers, chosen) -> pd.DataFrame:  # noqa: F821
    """The rows of ``controllers`` (one per agent, controller and ``k``: e.g.
    :func:`vinepaper.analysis.generalisation.controller_table`) for each agent's hybrid at its chosen ``k``
    (:func:`choose_k`), with its other controllers; an agent without a choice keeps no hybrid row."""
    pick = {(p, a): k for p, a, k in zip(chosen["profile"], chosen["algo"], chosen["k_m"], strict=True)}
    is_hybrid = controllers["controller"] == "hybrid"
    keep = [not h or np.isclose(pick.get((p, a), np.nan), k)
            for h, p, a, k in zip(is_hybrid, controllers["profile"], controllers["algo"], controllers["k_m"],
                                  strict=True)]
    return controllers[keep]
