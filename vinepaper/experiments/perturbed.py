"""The perturbed-rollout protocol: how much of a Table 1 cell is the one chaotic rollout it rests on
(``docs/model.md#perturbed-protocol``).

The paper's protocol drives each policy once per test scenario, from the scenario's first waypoint at heading
pi/2 (:func:`vinepaper.experiments.evaluation.rollout`). A closed loop is chaotic: a last-bit change of one torque
can move a route by tens of steps, so a cell of Table 1 carries a variance nothing reports. Here each policy drives
each test scenario :data:`K_DEFAULT` times from the nominal start perturbed far below anything a robot could
control — the heading by up to :data:`HEADING_SPREAD_DEG` and the position by up to :data:`POSITION_SPREAD_M` in x
and y, uniform, seeded — everything else the test protocol's (greedy actions, the recurrent state reset at every
waypoint, 2000 steps). All K rollouts of a scenario are one batch of :func:`vinepaper.experiments.evaluation.drive`.

A run's rollouts go to ``perturbed.csv.gz`` beside its ``evaluation.json``, one row per rollout with the metrics the
test protocol reports and the provenance a leg table carries; :func:`vinepaper.analysis.results.perturbed_summary`
turns them into per-seed means and spreads and a table over seeds. The nominal single rollout stays the paper's
protocol, reported as such.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vinepaper.experiments import evaluation
from vinepaper.sim import metrics
from vinepaper.sim.terrain import MapStack

K_DEFAULT = 32  # rollouts per policy and scenario
HEADING_SPREAD_DEG = 0.5  # [deg] the initial heading is pi/2 + U(-0.5, 0.5) degrees
POSITION_SPREAD_M = 0.01  # [m] the start is the first waypoint + U(-1, 1) cm in x and in y
RESULT_FILE = "perturbed.csv.gz"
COLUMNS = ("scenario", "rollout", "dtheta_deg", "dx_m", "dy_m", "success", "end_reason", "waypoints_reached",
           "path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps", "collision_steps")


def perturbations(k: int, seed: int, scenario_index: int) -> np.ndarray:
    """``(k, 3)`` draws ``(dtheta [deg], dx [m], dy [m])`` for one scenario: uniform within the spreads, from a
    generator seeded by ``(seed, scenario_index)``, so a scenario's draws do not depend on the others."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k must be a whole number of rollouts >= 1, got {k!r}")
    rng = np.random.default_rng([int(seed), int(scenario_index)])
    u = rng.uniform(-1.0, 1.0, (int(k), 3))
    return u * np.array([HEADING_SPREAD_DEG, POSITION_SPREAD_M, POSITION_SPREAD_M])


def perturbed_rollouts(policy, scenario, *, k: int = K_DEFAULT, seed: int = 0, scenario_index: int = 0,
                       max_steps: int = evaluation.TEST_MAX_STEPS) -> list[dict]:
    """``k`` rollouts of ``policy`` on ``scenario`` by the test protocol from perturbed starts, driven as one
    batch; one row per rollout (:data:`COLUMNS`)."""
    draws = perturbations(k, seed, scenario_index)
    wps = np.asarray(scenario.waypoints_m, dtype=np.float64)
    chains = [np.concatenate([wps[:1] + d[1:], wps[1:]]) for d in draws]
    theta0 = evaluation.TEST_HEADING + np.radians(draws[:, 0])
    grid = scenario.map.grid
    drives = evaluation.drive(policy, MapStack([grid]), [0] * len(chains), chains, theta0=theta0,
                              max_steps=max_steps, until="route")
    rows = []
    for i, (d, (dth, dx, dy)) in enumerate(zip(drives, draws, strict=True)):
        m = metrics.route_metrics(grid, d.states[:, :2])
        rows.append({"scenario": scenario.name, "rollout": i, "dtheta_deg": float(dth), "dx_m": float(dx),
                     "dy_m": float(dy), "success": d.finished, "end_reason": d.end_reason,
                     "waypoints_reached": int((d.reached >= 0).sum()), **m.as_dict()})
    return rows


def perturb_run(run, algo: str, *, map_source: str = "auto", k: int = K_DEFAULT, seed: int = 0, device: str = "cpu",
                world=None, write: bool = True, log=print):
    """The perturbed protocol for one run: its policy on each test scenario of the world, ``k`` rollouts each;
    written atomically to ``<run>/perturbed.csv.gz`` with provenance columns (unless ``write`` is False) and
    returned as a DataFrame."""
    import pandas as pd

    from vinepaper.experiments.runtables import finish, run_policy
    from vinepaper.sim.world import World

    _, policy = run_policy(run, algo, device)
    world = world or World(map_source)
    rows = [r for i, sc in enumerate(world.tests)
            for r in perturbed_rollouts(policy, sc, k=k, seed=seed, scenario_index=i)]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["k"], table["perturb_seed"] = k, seed
    table = finish(table, run, algo, "perturb", world, write=write)
    rate = table.groupby("scenario")["success"].mean().mul(100).round(1).to_dict()
    log(f"{Path(run).name}: {len(table)} perturbed rollouts (k = {k}); finished (%): {rate}")
    return table


def spread_note() -> str:
    """One line naming the perturbation, for tables and captions."""
    return (f"{K_DEFAULT} rollouts per seed and scenario from the nominal start perturbed by up to "
            f"±{HEADING_SPREAD_DEG:g}° of heading and ±{100 * POSITION_SPREAD_M:g} cm in x and y "
            f"(uniform, seeded); {math.degrees(evaluation.TEST_HEADING):.0f}° nominal heading")
