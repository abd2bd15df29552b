"""One run's leg table: its policy driven over every leg of the scenario benchmark and of the two test scenarios
by the leg protocol (:mod:`vinepaper.experiments.benchmark`), written beside the run (``benchmark.csv.gz``), and
the leg tables of many runs collected (driven again only where one is missing or out of date). The shell around
the benchmark's pure parts, as :mod:`vinepaper.experiments.runtables` is around every other run table's."""

from __future__ import annotations

import time
from pathlib import Path

from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import runtables
from vinepaper.experiments.runtables import finish, run_policy


def benchmark_run(run, algo: str, *, map_source: str = "auto", controllers=("raw", "hybrid"), k_sweep=eb.K_SWEEP,
                  device: str = "cpu", world=None, write: bool = True, log=print):
    """Every leg of the benchmark and of the two test scenarios driven by the run's policy under each of ``controllers``
    (the hybrid once per k of ``k_sweep``); written atomically to ``<run>/benchmark.csv.gz`` with provenance columns
    (unless ``write`` is False) and returned as a DataFrame."""
    import pandas as pd

    from vinepaper.sim.world import World

    _, policy = run_policy(run, algo, device)
    world = world or World(map_source)
    scenarios = eb.scenarios_for(world)
    t0 = time.perf_counter()
    table = pd.DataFrame(eb.benchmark_policy(policy, scenarios, controllers=controllers, k_sweep=k_sweep))
    table["bench_id"] = eb.bench_id(k_sweep)
    table = finish(table, run, algo, "benchmark", world, write=write)
    done = table[table["controller"] == "raw"].groupby("kind")["finished"].mean().mul(100).round(1).to_dict()
    log(f"{Path(run).name}: {len(scenarios)} scenarios, {len(table)} legs driven in {time.perf_counter() - t0:.0f} s; "
        f"raw legs finished (%): {done}")
    return table


def collect(root, seed_map: dict, *, profile: str, map_source: str = "auto", compute_missing: bool = True,
            log=print):
    """The leg tables of every run ``<root>/<algo>-seed<N>/`` of ``seed_map``, concatenated: a run's
    ``benchmark.csv.gz`` where it was driven on this map against this benchmark and protocol (its ``map`` and
    ``bench_id`` columns), else driven now (:func:`vinepaper.experiments.runtables.collect`, as every run table)."""
    return runtables.collect("benchmark", root, seed_map, profile=profile, map_source=map_source,
                             compute_missing=compute_missing, log=log)
