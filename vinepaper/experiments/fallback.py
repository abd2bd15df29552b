"""The fallback switch as a controller of its own (``docs/model.md#fallback``): a path-conditioned agent's policy
with the tracker taking over near rough ground (:class:`vinepaper.agents.fallback.FallbackPolicy`), its one
threshold chosen on the validation legs, then driven over the benchmark. Both go to one table beside the run,
``fallback.csv.gz`` (``table``: ``"validation"``, a row per leg and candidate threshold; ``"benchmark"``, a row per
leg at the chosen one), every leg by the benchmark's leg protocol (:func:`vinepaper.experiments.benchmark.run_legs`)
on the raw waypoints, as the agent is driven raw. The benchmark plays no part in the choice.
"""

from __future__ import annotations

from pathlib import Path

from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import validation

RESULT_FILE = "fallback.csv.gz"
#: The candidate thresholds on the look-ahead impassability, in (0, 1) (0, the tracker alone, is a controller of the
#: benchmark already; above 1, the agent alone, is the agent's own row)
THRESHOLDS = (0.1, 0.2, 0.35, 0.5, 0.65, 0.8)
#: Every column :func:`fallback_run` writes that ``vinepaper verify`` compares (the measured times are not).
COLUMNS = ("table", "controller", "threshold", "scenario", "kind", "leg", "leg_kind", "finished", "end_reason",
           "failure", "path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps",
           "collision_steps", "tracker_pct")


def choose(table) -> float:
    """The threshold that finishes the most validation legs; ties go to fewer collision steps per leg, then fewer
    steps (median of the finished legs), then the higher threshold, where the agent drives more
    (:func:`vinepaper.experiments.choice.best`)."""
    from vinepaper.experiments.choice import best

    val = table[table["table"] == "validation"]
    if val.empty:
        raise ValueError("no validation legs to choose the fallback threshold from")
    return float(best(val, "threshold", lambda t: -float(t)))


def drive(policy, scenarios, threshold: float, *, timed: bool = False) -> list[dict]:
    """Every leg of ``scenarios`` driven by ``policy`` (a :class:`~vinepaper.agents.pathfollow.PathPolicy`) with the
    switch at ``threshold``; one row per leg, with the share of its steps the tracker drove (``tracker_pct``) and,
    with ``timed``, the switched policy's compute per control step (``inference_ms``, a measurement)."""
    from vinepaper.agents.fallback import FallbackPolicy
    from vinepaper.agents.pathfollow import PathPolicy

    def switched():
        return FallbackPolicy(PathPolicy(policy.policy, policy.mode, policy.bound), threshold)

    ms = eb.step_time_ms(switched()) if timed else 0.0
    fb = switched()
    runs = eb.run_legs(fb, scenarios, "raw")
    rows = eb.leg_rows(runs, scenarios, ms_per_step=ms)
    shares = fb.shares([r["n_steps"] for r in rows])
    return [{"controller": "fallback", "k_m": float("nan"), "threshold": float(threshold), **r,
             "tracker_pct": 100.0 * float(share)} for r, share in zip(rows, shares, strict=True)]


def fallback_run(run, algo: str, *, map_source: str = "auto", device: str = "cpu", world=None,
                 thresholds=THRESHOLDS, n_synthetic: int = validation.N_SYNTHETIC, write: bool = True, log=print):
    """The fallback switch on a path-conditioned agent's run: every candidate of ``thresholds`` over the validation
    legs (``n_synthetic`` vineyards), the chosen one (:func:`choose`) over the benchmark; written atomically to
    ``<run>/fallback.csv.gz`` with provenance columns (unless ``write`` is False) and returned as a DataFrame.

    :raises ValueError: ``algo`` does not follow a path (only a path-conditioned agent has a tracker to fall back
        on)."""
    import pandas as pd

    from vinepaper.agents.pathfollow import PathPolicy
    from vinepaper.agents.registry import AGENTS
    from vinepaper.experiments.runtables import finish, run_policy
    from vinepaper.sim.world import World

    if algo in AGENTS and AGENTS[algo].path is None:
        path_agents = ", ".join(a for a, s in AGENTS.items() if s.path is not None)
        raise ValueError(f"{algo!r} does not follow a path, so it has no tracker to fall back on: the fallback switch "
                         f"is for the path-conditioned agents ({path_agents})")
    _, policy = run_policy(run, algo, device)
    if not isinstance(policy, PathPolicy):
        raise ValueError(f"{algo!r}'s policy does not follow a path: the fallback switch needs a path agent's")
    world = world or World(map_source)
    val = validation.scenarios_for(world, n_synthetic)
    rows = []
    for t in thresholds:
        part = drive(policy, val, t)
        rows += [{"table": "validation", **r} for r in part]
        steps = max(sum(r["n_steps"] for r in part), 1)
        tracker = sum(r["tracker_pct"] * r["n_steps"] for r in part) / steps
        log(f"{Path(run).name} fallback at {t:g}: {sum(r['finished'] for r in part)} of {len(part)} validation legs "
            f"finished, {sum(r['collision_steps'] for r in part) / max(len(part), 1):.1f} collision steps per leg, "
            f"the tracker drove {tracker:.0f} % of the steps")
    chosen = choose(pd.DataFrame(rows))
    bench = drive(policy, eb.scenarios_for(world), chosen, timed=True)
    rows += [{"table": "benchmark", **r} for r in bench]
    table = pd.DataFrame(rows)
    table["bench_id"] = eb.bench_id()
    table = finish(table, run, algo, "fallback", world, write=write)
    done = table[table["table"] == "benchmark"].groupby("kind")["finished"].mean().mul(100).round(1).to_dict()
    log(f"{Path(run).name}: fallback threshold {chosen:g} (chosen on {len(val)} validation scenarios); benchmark legs "
        f"finished (%): {done}")
    return table


def tables(runs: dict, *, map_source: str = "auto", log=print):
    """Every committed fallback table (its validation and benchmark rows) of the path agents in ``runs``
    (``{profile: (root, {agent: [seeds]})}``, :attr:`vinepaper.experiments.runtables.Sources.runs`) driven on this
    map against this benchmark, never driving one (a seed without one is left out, saying so)."""
    import pandas as pd

    from vinepaper.agents.registry import AGENTS
    from vinepaper.analysis.runs import split_agent
    from vinepaper.experiments import runtables

    parts = []
    for profile, (root, seed_map) in runs.items():
        path_agents = {a: s for a, s in seed_map.items()
                       if (spec := AGENTS.get(split_agent(a)[0])) is not None and spec.path is not None}
        if path_agents:
            parts.append(runtables.collect("fallback", root, path_agents, profile=profile, map_source=map_source,
                                           compute_missing=False, skip_missing=True, log=log))
    parts = [t for t in parts if len(t)]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def benchmark_rows(table):
    """The benchmark legs of fallback ``table`` (:func:`tables`), at each run's chosen threshold; ``controller``
    ``"fallback"``."""
    return table[table["table"] == "benchmark"].reset_index(drop=True) if len(table) else table


def collect(runs: dict, *, map_source: str = "auto", log=print):
    """The benchmark rows (:func:`benchmark_rows`) of :func:`tables` of ``runs``."""
    return benchmark_rows(tables(runs, map_source=map_source, log=log))
