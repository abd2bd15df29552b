"""Every policy on the alternative test crops (``docs/model.md#crops``): the test protocol's nominal rollout on each
of :data:`N_CROPS` alternative crops per test scenario (:func:`vinepaper.sim.crops.alternative_crops`), all crops of
a scenario driven as one batch of the episode loop. A run's rows go to ``crops.csv.gz`` beside its
``evaluation.json``; notebook 06 sets them against weighted A* on the same crops, vinepaper's chosen crops and the
paper's numbers.
"""

from __future__ import annotations

from pathlib import Path

from vinepaper.experiments import evaluation
from vinepaper.sim import metrics
from vinepaper.sim.terrain import MapStack

N_CROPS = 20  # alternative crops per test scenario
RESULT_FILE = "crops.csv.gz"
COLUMNS = ("scenario", "crop", "success", "end_reason", "path_length_m", "avg_impassability_pct",
           "max_impassability_pct", "n_steps", "collision_steps")


def crop_sets(world, n: int = N_CROPS, seed: int = 0) -> dict[str, list]:
    """``{test scenario: its n alternative crops}`` of ``world`` (the aerial map's; empty on a synthetic world, which
    has no region to move a crop in)."""
    from vinepaper.sim.crops import alternative_crops

    if not world.is_aerial:
        return {}
    return {sc.name: alternative_crops(world.full_map, sc, n=n, seed=seed) for sc in world.tests}


def crop_rollouts(policy, crops) -> list[dict]:
    """The test protocol's rollout of ``policy`` on each scenario of ``crops`` (the same waypoints, other maps),
    one batch; one row per crop (:data:`COLUMNS`)."""
    stack = MapStack([c.map.grid for c in crops])
    drives = evaluation.drive(policy, stack, list(range(len(crops))), [c.waypoints_m for c in crops], until="route")
    rows = []
    for c, d in zip(crops, drives, strict=True):
        m = metrics.route_metrics(c.map.grid, d.states[:, :2])
        scen, _, where = c.name.partition("@")
        rows.append({"scenario": scen, "crop": where, "success": d.finished, "end_reason": d.end_reason,
                     **m.as_dict()})
    return rows


def crops_run(run, algo: str, *, map_source: str = "auto", n: int = N_CROPS, device: str = "cpu", world=None,
              sets=None, write: bool = True, log=print):
    """:func:`crop_rollouts` of one run's policy on every test scenario's alternative crops; written atomically to
    ``<run>/crops.csv.gz`` with provenance columns (unless ``write`` is False) and returned as a DataFrame."""
    import pandas as pd

    from vinepaper.experiments.runtables import finish, run_policy
    from vinepaper.sim.world import World

    _, policy = run_policy(run, algo, device)
    world = world or World(map_source)
    sets = crop_sets(world, n) if sets is None else sets
    if not sets:
        raise ValueError("alternative test crops are cut from the aerial map: this world is synthetic")
    table = pd.DataFrame([r for crops in sets.values() for r in crop_rollouts(policy, crops)], columns=list(COLUMNS))
    table = finish(table, run, algo, "crops", world, write=write)
    log(f"{Path(run).name}: {len(table)} alternative crops driven; finished (%): "
        f"{table.groupby('scenario')['success'].mean().mul(100).round(1).to_dict()}")
    return table


def planner_rows(sets, planners=("weighted_astar", "straight_line")) -> list[dict]:
    """The classical planners' geometric metrics on every alternative crop (as notebook 03's on the chosen ones)."""
    from vinepaper.planners.baselines import run_baselines

    rows = []
    for crops in sets.values():
        for c in crops:
            scen, _, where = c.name.partition("@")
            for r in run_baselines(c, planners=planners):
                if r.geometric is not None:
                    rows.append({"algo": r.planner, "scenario": scen, "crop": where, "success": True,
                                 **r.geometric.as_dict()})
    return rows
