"""Agents, planners and the hybrid controller on the scenario benchmark (``docs/model.md#benchmark``).

**The leg protocol.** Every leg of every scenario is driven on its own, like one leg of the paper's test
protocol (:mod:`vinepaper.experiments.evaluation`): from its first waypoint, at rest, heading pi/2, a fresh
recurrent state, greedy actions, until the robot is within the acceptance radius of the leg's goal, leaves the
crop, reaches a non-finite state, or after :data:`LEG_STEPS` control steps (the training episodes' limit).
Collisions and entrapment are recorded and the robot drives on. A leg is *finished* when its goal is reached; a
scenario is a *success* when every leg is. Legs run independently, so one pinned leg does not fail the rest.

**Controllers** (:func:`controllers`):

* ``"raw"`` — the agent drives straight at the leg's goal, as in the paper;
* ``"hybrid"`` — weighted A* plans the leg once; its path is thinned into intermediate waypoints every ``k``
  metres (:func:`thin_path`) and the agent drives between them, each reached waypoint making the next one active
  (``d0`` restarts, the recurrent state is reset: the test protocol's waypoint switch). An intermediate waypoint
  counts as reached within :data:`SWITCH_M` (0.6 m, the pure-pursuit tracker's lookahead: it guides, it is not a
  goal); the leg's goal keeps the MDP's 0.3 m. With 0.3 m everywhere the agents overshoot the intermediate
  waypoints and circle back (spinning and leaving the crop rise; recurrent SAC seed 1 at k = 2 m finishes 89.9 %
  of the benchmark's legs against 97.9 % with 0.6 m);
* ``"tracker"`` — weighted A* plus the pure-pursuit tracker of notebook 03, no learning; it, MPPI and any other
  agent-free controller are registered in :mod:`vinepaper.experiments.controllers` and drive their legs through
  the same loop, by the same rules; the scenario sets are registered in :mod:`vinepaper.experiments.scenariosets`.

All legs of all scenarios are driven at once: one batched MDP step (:func:`vinepaper.sim.mdp.transition`) and
one batched policy call per control step. Policies are evaluated in float64 and their torques rounded to
:data:`vinepaper.sim.mdp.TORQUE_QUANTUM` (``docs/model.md#exact-evaluation``), so the CPU and thread count do not
change a rollout; a recurrent policy's state is not rounded, so a table is exact for its own batch (every leg).

**Compute per query** follows notebook 03's cost-per-query terms: planning time (weighted A*'s measured
runtime) plus inference time (control steps x the policy's measured single-robot time per step).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from vinepaper.analysis.generalisation import LEG_COLUMNS, legs_finished_ci, scenario_table  # noqa: F401
from vinepaper.experiments import evaluation, scenariosets
from vinepaper.planners import PlanningError, weighted_astar
from vinepaper.sim import mdp, metrics
from vinepaper.sim.layout import TEST_HEADING
from vinepaper.sim.scenarios import Scenario
from vinepaper.sim.terrain import MapStack

LEG_STEPS = mdp.MDPParams().max_steps  # [steps] a leg's limit: the training episodes' (docs/model.md#episode-end)
AGENT_CONTROLLERS = ("raw", "hybrid")  # what drives an agent; the agent-free controllers are registered


def controllers() -> tuple[str, ...]:
    """Every controller :func:`run_legs` drives: ``raw``, ``hybrid`` and the registered agent-free ones
    (:data:`vinepaper.experiments.controllers.CONTROLLERS`: the pure-pursuit tracker, MPPI and any other)."""
    from vinepaper.experiments.controllers import CONTROLLERS

    return (*AGENT_CONTROLLERS, *CONTROLLERS)
K_SWEEP = (1.0, 2.0, 3.0, 4.0, 5.0)  # [m] the hybrid's waypoint spacings
SWITCH_M = 0.6  # [m] the hybrid's intermediate waypoints count as reached this close: the tracker's lookahead


@dataclass(frozen=True)
class LegRun:
    """One leg driven: its positions and how it ended."""

    scenario: str
    leg: int
    points: np.ndarray  # (T + 1, 2) [m]
    thetas: np.ndarray  # (T + 1,) [rad]
    finished: bool
    end_reason: str  # goal, step_limit, off_map, non_finite
    n_waypoints: int  # waypoints driven through (2 for a raw leg)
    plan_ms: float = 0.0
    control_ms: float = 0.0  # [ms] an agent-free controller's own measured time over the leg (0: not measured)


def thin_path(points_m, k_m: float) -> np.ndarray:
    """``points_m`` ``(n, 2)`` [m] thinned to waypoints every ``k_m`` metres of arc length, the path's end last
    (its start is not repeated). A path shorter than ``1.5 k_m`` keeps only its end."""
    if not (isinstance(k_m, int | float) and math.isfinite(k_m) and k_m > 0):
        raise ValueError(f"k_m must be a positive spacing in metres, got {k_m!r}")
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    marks = np.arange(k_m, s[-1] - 0.5 * k_m, k_m)
    mids = np.stack([np.interp(marks, s, p[:, 0]), np.interp(marks, s, p[:, 1])], axis=1)
    return np.concatenate([mids, p[-1:]])


def plan_leg(grid, a, b) -> tuple[np.ndarray | None, float]:
    """Weighted A*'s path ``(n, 2)`` [m] from cell ``a`` to cell ``b`` and its runtime [ms] (None if none)."""
    try:
        res = weighted_astar(grid, tuple(int(v) for v in a), tuple(int(v) for v in b))
    except PlanningError:
        return None, 0.0
    return res.points, 1000.0 * res.runtime_s


def drive(policy, maps: MapStack, map_ids, chains, *, max_steps: int = LEG_STEPS, theta0: float = TEST_HEADING,
          params: mdp.MDPParams | None = None, switch_m: float | None = None, reset_state: bool = True) -> list[dict]:
    """The leg protocol for N robots at once: :func:`vinepaper.experiments.evaluation.drive` (the one episode
    loop) by the test protocol's rules, robot i from ``chains[i][0]`` through ``chains[i][1:]`` ([m]) on map
    ``map_ids[i]``; returns per robot ``{points, thetas, finished, end_reason}``.

    :param switch_m: [m] an intermediate waypoint (not a chain's last) also counts as reached within this
        distance (None: only the MDP's acceptance radius, 0.3 m).
    :param reset_state: reset the policy's recurrent state when a waypoint is reached (the test protocol).
    """
    runs = evaluation.drive(policy, maps, map_ids, chains, theta0=theta0, max_steps=max_steps, params=params,
                            until="route", switch_m=switch_m, reset_state=reset_state)
    return [{"points": d.states[:, :2].copy(), "thetas": d.states[:, 2].copy(), "finished": d.finished,
             "end_reason": d.end_reason} for d in runs]


def _legs(scenarios):
    for si, sc in enumerate(scenarios):
        for k in range(len(sc.waypoints) - 1):
            yield si, sc, k, sc.waypoints[k], sc.waypoints[k + 1]


def run_legs(policy, scenarios, controller: str = "raw", *, k_m: float = 2.0, max_steps: int = LEG_STEPS,
             params: mdp.MDPParams | None = None, switch_m: float | None = SWITCH_M,
             reset_state: bool = True) -> list[LegRun]:
    """Every leg of ``scenarios`` driven by ``controller`` (:func:`controllers`); ``policy`` is unused by an
    agent-free controller (``"tracker"``). A leg weighted A* cannot plan (never the case on the benchmark) is
    driven raw by ``"hybrid"`` and not finished by an agent-free controller."""
    if controller not in controllers():
        raise ValueError(f"unknown controller {controller!r}: use one of {', '.join(controllers())}")
    scenarios = list(scenarios)
    maps = MapStack([sc.map.grid for sc in scenarios])
    res = scenarios[0].map.resolution if scenarios else 0.1
    legs = list(_legs(scenarios))
    plans = [plan_leg(sc.map.grid, a, b) if controller != "raw" else (None, 0.0) for _, sc, _, a, b in legs]
    if controller not in AGENT_CONTROLLERS:
        return _controller_legs(controller, legs, plans, maps, res, max_steps=max_steps, params=params)
    chains = []
    for (_si, _sc, _k, a, b), (path, _) in zip(legs, plans, strict=True):
        a_m, b_m = np.asarray(a) * res, np.asarray(b) * res
        if controller == "hybrid" and path is not None:
            mids = thin_path(path, k_m)
            mids[-1] = b_m
            chains.append(np.concatenate([a_m[None], mids]))
        else:
            chains.append(np.stack([a_m, b_m]))
    runs = drive(policy, maps, [si for si, *_ in legs], chains, max_steps=max_steps, params=params,
                 switch_m=switch_m if controller == "hybrid" else None, reset_state=reset_state)
    return [LegRun(sc.name, k, r["points"], r["thetas"], r["finished"], r["end_reason"], len(c), ms)
            for (si, sc, k, a, b), r, c, (_, ms) in zip(legs, runs, chains, plans, strict=True)]


def _controller_legs(controller: str, legs, plans, maps, res, *, max_steps: int, params) -> list[LegRun]:
    """The legs driven by an agent-free controller: all at once through the episode loop, each robot following
    weighted A*'s path of its leg (:class:`vinepaper.planners.following.Following`); a leg weighted A* could not
    plan is not finished (``no_plan``)."""
    from vinepaper.experiments.controllers import CONTROLLERS
    from vinepaper.planners.following import Following

    todo = [i for i, (path, _) in enumerate(plans) if path is not None]
    grids = [legs[i][1].map.grid for i in todo]
    following = Following([plans[i][0] for i in todo], grids, CONTROLLERS[controller].start)
    chains = [np.stack([np.asarray(legs[i][3]), np.asarray(legs[i][4])]) * res for i in todo]
    runs = dict(zip(todo, drive(following, maps, [legs[i][0] for i in todo], chains, max_steps=max_steps,
                                params=params, reset_state=False), strict=True))
    seconds = dict(zip(todo, following.seconds, strict=True))
    out = []
    for i, ((_si, sc, k, a, _b), (_path, ms)) in enumerate(zip(legs, plans, strict=True)):
        if i not in runs:
            pts = np.asarray(a, dtype=np.float64)[None] * res
            out.append(LegRun(sc.name, k, pts, np.array([TEST_HEADING]), False, "no_plan", 2, ms))
            continue
        r = runs[i]
        out.append(LegRun(sc.name, k, r["points"], r["thetas"], r["finished"], r["end_reason"], 2, ms,
                          1000.0 * seconds[i]))
    return out


def failure_mode(run: LegRun, grid, *, window: int = 200) -> str:
    """Why a leg was not finished, from its last ``window`` steps: ``"left the crop"`` (off the map),
    ``"spinning"`` (turned through more than two full turns while moving less than 1 m), ``"pinned"`` (in
    collision on more than half of them), ``"stalled"`` (moved less than 0.5 m), else ``"wandering"`` (still
    driving when the step limit came); ``""`` for a finished leg."""
    if run.finished:
        return ""
    if run.end_reason == "off_map":
        return "left the crop"
    pts, th = run.points[-window:], run.thetas[-window:]
    turned = float(np.abs((np.diff(th) + math.pi) % (2 * math.pi) - math.pi).sum()) if len(th) > 1 else 0.0
    moved = float(np.hypot(*(pts.max(axis=0) - pts.min(axis=0))))
    if turned > 4 * math.pi and moved < 1.0:
        return "spinning"
    if len(pts) > 1 and metrics.collision_series(grid, pts).mean() > 0.5:
        return "pinned"
    return "stalled" if moved < 0.5 else "wandering"


def step_time_ms(policy, *, n: int = 200, seed: int = 0) -> float:
    """The policy's single-robot inference time per control step [ms] (median of ``n`` timed calls on random
    observations, the recurrent state carried). A path-conditioned policy (one with ``observe_state``) is shown a
    robot at rest on an open field 8 m from its goal: its time includes the tracker's step and the path features."""
    rng = np.random.default_rng(seed)
    obs = rng.random((n, mdp.OBS_DIM)).astype(np.float32)
    if hasattr(policy, "observe_state"):
        params = mdp.MDPParams()
        policy.observe_state(mdp.reset_state(np.zeros(1, dtype=np.int64), np.array([[2.0, 6.0]]),
                                             np.array([[10.0, 6.0]]), 0.0, params),
                             MapStack([np.zeros((121, 121), dtype=np.float32)]), params)
    rstate, times = None, []
    for i in range(n):
        t0 = time.perf_counter()
        _, rstate = policy.predict(obs[i], rstate, np.array([i == 0]), deterministic=True)
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def leg_rows(runs: list[LegRun], scenarios, *, ms_per_step: float = 0.0) -> list[dict]:
    """One table row per leg (:data:`LEG_COLUMNS`): the leg's metrics on the executed positions
    (:func:`vinepaper.sim.metrics.route_metrics`), its failure mode and compute per query."""
    by_name = {sc.name: sc for sc in scenarios}
    rows = []
    for r in runs:
        sc = by_name[r.scenario]
        m = metrics.route_metrics(sc.map.grid, r.points)
        kinds = getattr(sc, "leg_kinds", ())
        rows.append({"scenario": r.scenario, "kind": getattr(sc, "kind", "paper"), "leg": r.leg,
                     "leg_kind": kinds[r.leg] if r.leg < len(kinds) else "", "finished": r.finished,
                     "end_reason": r.end_reason, "failure": failure_mode(r, sc.map.grid), **m.as_dict(),
                     "plan_ms": r.plan_ms, "inference_ms": r.control_ms or ms_per_step * m.n_steps,
                     "n_waypoints": r.n_waypoints})
    return rows


def _astar_leg(grid, a, b, res):
    path, ms = plan_leg(grid, a, b)
    return path, ms


def _straight_leg(grid, a, b, res):
    straight = np.stack([np.asarray(a), np.asarray(b)]) * res
    return np.linspace(straight[0], straight[1], 50), 0.0


def _planned_leg(name):
    """A registered planner's path on a leg, densified for its metrics (every 0.05 m), and its runtime [ms]."""
    from vinepaper.planners import get_planner
    from vinepaper.planners.baselines import densify

    def leg(grid, a, b, res):
        try:
            r = get_planner(name)(grid, tuple(int(v) for v in a), tuple(int(v) for v in b))
        except PlanningError:
            return None, 0.0
        return densify(r.points, 0.05), 1000.0 * r.runtime_s

    return leg


#: How the benchmark's own planners are measured on a leg (any other registered one: :func:`_planned_leg`):
#: weighted A*'s path as planned, the straight line at 50 points.
LEG_PATHS = {"weighted_astar": _astar_leg, "straight_line": _straight_leg}


def planner_rows(scenarios) -> list[dict]:
    """The geometric metrics per leg of every planner of :data:`vinepaper.planners.BENCHMARK_PLANNERS` (weighted
    A*, the straight line and any registered with ``benchmark=True``; paths, not driven)."""
    from vinepaper.planners import BENCHMARK_PLANNERS

    rows = []
    for _, sc, k, a, b in _legs(scenarios):
        for name in BENCHMARK_PLANNERS:
            dense, ms = LEG_PATHS.get(name, _planned_leg(name))(sc.map.grid, a, b, sc.map.resolution)
            row = {"scenario": sc.name, "kind": getattr(sc, "kind", "paper"), "leg": k, "planner": name,
                   "ok": dense is not None, "plan_ms": ms}
            if dense is not None:
                m = metrics.route_metrics(sc.map.grid, dense)
                row.update({"path_length_m": m.path_length_m, "avg_impassability_pct": m.avg_impassability_pct,
                            "max_impassability_pct": m.max_impassability_pct})
            rows.append(row)
    return rows


def benchmark_policy(policy, scenarios, *, controllers=("raw",), k_sweep=K_SWEEP, max_steps: int = LEG_STEPS,
                     params: mdp.MDPParams | None = None) -> list[dict]:
    """Leg rows of ``policy`` under each of ``controllers`` (the hybrid once per ``k`` of ``k_sweep``), each row
    tagged with ``controller`` and ``k_m``."""
    ms = step_time_ms(policy)
    rows = []
    for c in controllers:
        for k in (k_sweep if c == "hybrid" else (None,)):
            runs = run_legs(policy, scenarios, c, k_m=k or 2.0, max_steps=max_steps, params=params)
            for row in leg_rows(runs, scenarios, ms_per_step=ms if c in AGENT_CONTROLLERS else 0.0):
                rows.append({"controller": c, "k_m": k if k is not None else float("nan"), **row})
    return rows


# -------------------------------------------------------------------------------------------- one run
RESULT_FILE = "benchmark.csv.gz"  # beside a run's evaluation.json; published with it
def protocol(k_sweep=K_SWEEP) -> str:
    """The leg protocol's settings in words, the hybrid's spacings ``k_sweep`` [m] among them."""
    return f"legs-v1 steps={LEG_STEPS} heading=pi/2 switch={SWITCH_M} k={'/'.join(f'{k:g}' for k in k_sweep)}"


PROTOCOL = protocol()


def bench_id(k_sweep=K_SWEEP) -> str:
    """What a leg table was driven against: the leg protocol's settings (the hybrid's ``k_sweep`` among them) and a
    hash of ``data/benchmark.json`` and ``data/scenarios.json``. Stored in every row (``bench_id``);
    :func:`collect` re-drives a table whose id differs."""
    import hashlib

    from vinepaper import paths

    h = hashlib.sha256((protocol(k_sweep) + "".join(f" +{name}" for name in scenariosets.extra())).encode())
    for f in ("benchmark.json", "scenarios.json"):
        h.update((paths.DATA / f).read_bytes())
    return h.hexdigest()[:12]


def scenarios_for(world) -> list[Scenario]:
    """The benchmark's scenarios for ``world`` (a :class:`vinepaper.sim.world.World`): every registered scenario
    set's (:mod:`vinepaper.experiments.scenariosets`): the aerial scenarios with the aerial map, the synthetic ones,
    then the world's two test scenarios (kind ``"test"``) so the same table holds both."""
    return scenariosets.scenarios(world)


#: Columns that are measurements (they cannot repeat) and that ``vinepaper verify`` does not compare.
MEASURED_COLUMNS = ("plan_ms", "inference_ms")


def tracker_table(world, names=None) -> pd.DataFrame:  # noqa: F821
    """Every leg driven by each agent-free controller of ``names`` (default: every registered one, e.g. weighted
    A* + the pure-pursuit tracker), one row per leg tagged with its ``controller``."""
    import pandas as pd

    from vinepaper.experiments.controllers import CONTROLLERS

    scenarios = scenarios_for(world)
    rows = [{"controller": c, "k_m": float("nan"), **r}
            for c in (CONTROLLERS if names is None else names)
            for r in leg_rows(run_legs(None, scenarios, c), scenarios)]
    return pd.DataFrame(rows)
