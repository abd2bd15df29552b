"""Free choices made on validation data (``docs/model.md#validation``): every run's policy drives every leg of the
validation scenarios (:func:`vinepaper.sim.validation.validation_scenarios`) by the benchmark's leg protocol, on the
raw waypoints and under the hybrid at each ``k`` of :data:`vinepaper.experiments.benchmark.K_SWEEP`. A run's rows go
to ``validation.csv.gz`` beside its ``benchmark.csv.gz``. :func:`vinepaper.analysis.generalisation.choose_k` picks
each agent's look-ahead from them (its seeds pooled); notebook 07 reports the benchmark at that ``k``, so the
benchmark plays no part in choosing it.
"""

from __future__ import annotations

from pathlib import Path

from vinepaper.experiments import benchmark as eb

RESULT_FILE = "validation.csv.gz"
CONTROLLERS = ("raw", "hybrid")  # the hybrid once per k of K_SWEEP
#: Every column :func:`validation_run` writes that ``vinepaper verify`` compares (the measured times are not).
COLUMNS = ("controller", "k_m", "scenario", "kind", "leg", "leg_kind", "finished", "end_reason", "failure",
           "path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps", "collision_steps",
           "n_waypoints")


N_SYNTHETIC = 16  # synthetic vineyards of the validation set (a profile may ask for fewer: smoke)


def scenarios_for(world, n_synthetic: int = N_SYNTHETIC) -> list:
    """The validation scenarios of ``world``: two aerial crops of the training region and ``n_synthetic`` synthetic
    vineyards with the aerial map, the same vineyards without it (the first ``n`` of one stream)."""
    from vinepaper.sim.validation import validation_scenarios

    return validation_scenarios(world.full_map if world.is_aerial else None, n_synthetic=n_synthetic)


def validation_run(run, algo: str, *, map_source: str = "auto", device: str = "cpu", world=None, scenarios=None,
                   n_synthetic: int = N_SYNTHETIC, k_sweep=eb.K_SWEEP, write: bool = True, log=print):
    """Every validation leg driven by the run's policy under :data:`CONTROLLERS` (the hybrid once per k of ``k_sweep``;
    ``scenarios``, default :func:`scenarios_for` with ``n_synthetic`` vineyards); written atomically to
    ``<run>/validation.csv.gz`` with provenance columns (unless ``write`` is False) and returned as a DataFrame."""
    import pandas as pd

    from vinepaper.experiments.runtables import finish, run_policy
    from vinepaper.sim.world import World

    _, policy = run_policy(run, algo, device)
    world = world or World(map_source)
    scenarios = scenarios_for(world, n_synthetic) if scenarios is None else scenarios
    table = finish(pd.DataFrame(eb.benchmark_policy(policy, scenarios, controllers=CONTROLLERS, k_sweep=k_sweep)),
                   run, algo, "validate", world, write=write)
    done = (table.assign(k=table["k_m"].fillna(0)).groupby(["controller", "k"])["finished"].mean().mul(100)
            .round(1).to_dict())
    log(f"{Path(run).name}: {len(scenarios)} validation scenarios, {len(table)} legs driven; legs finished (%): "
        + ", ".join(f"{c}{'' if c == 'raw' else f' k={k:g}'} {v}" for (c, k), v in done.items()))
    return table
