"""Compute per control step of the path-following controllers: the pure-pursuit tracker, MPPI (with the settings
chosen on the validation legs), and the committed residual agent (``pretrained/beyond/sac_residual-seed0``: weighted
A* + the tracker + its learned residual, alone and with its fallback switch at its chosen threshold), on every leg of
the two test scenarios, beside a plain reference for MPPI's rollouts: the same K x H robot steps one sample at a
time in a Python loop. Every controller is driven by the episode loop, one leg at a time: the tracker's and MPPI's
time is their control law's alone (timed per robot by the loop's ``Following``), the agents' includes the MDP's
step, weighted A*'s plan and the tracker's step.

    python benchmarks/bench_controllers.py              # every test leg
    python benchmarks/bench_controllers.py --tiny       # one leg, 16 MPPI samples (CI)

Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np


def reference_update_ms(state, mp, rp, repeats: int = 3) -> float:
    """[ms] one MPPI step's rollouts done one sample and one step at a time (the plain reference)."""
    from vinepaper.sim import robot

    rng = np.random.default_rng(0)
    u = rng.normal(0, mp.noise_std, (mp.samples, mp.horizon, 4))
    t0 = time.perf_counter()
    for _ in range(repeats):
        for k in range(mp.samples):
            s = state.copy()
            for t in range(mp.horizon):
                s = robot.step(s, u[k, t], rp)
    return 1e3 * (time.perf_counter() - t0) / repeats


def agent_rows(legs, *, max_steps: int) -> list[dict]:
    """The committed residual agent (and its fallback switch) on ``legs`` ``[(scenario, leg)]``, one leg at a time
    through the leg protocol; none where the agent is not committed."""
    import pandas as pd

    from vinepaper import paths
    from vinepaper.agents import load_policy
    from vinepaper.agents.fallback import FallbackPolicy
    from vinepaper.agents.pathfollow import PathPolicy
    from vinepaper.experiments import benchmark as eb
    from vinepaper.sim import metrics

    run = paths.PRETRAINED / "beyond" / "sac_residual-seed0"
    if not (run / paths.POLICY_FILE).exists():
        return []
    policy = load_policy("sac_residual", run / paths.POLICY_FILE)
    drivers = [("residual", lambda: PathPolicy(policy.policy, policy.mode, policy.bound))]
    if (run / "fallback.csv.gz").exists():
        t = pd.read_csv(run / "fallback.csv.gz", usecols=["table", "threshold"])
        theta = float(t.loc[t["table"] == "benchmark", "threshold"].iloc[0])
        drivers.append((f"res.+fallback {theta:g}", lambda: FallbackPolicy(
            PathPolicy(policy.policy, policy.mode, policy.bound), theta)))
    rows = []
    for name, make in drivers:
        steps = secs = finished = collisions = 0
        for sc, k in legs:
            one = replace(sc, waypoints=sc.waypoints[k:k + 2])  # the leg alone
            t0 = time.perf_counter()
            (run_,) = eb.run_legs(make(), [one], "raw", max_steps=max_steps)
            secs += time.perf_counter() - t0
            steps += len(run_.points) - 1
            finished += run_.finished
            collisions += metrics.route_metrics(sc.map.grid, run_.points).collision_steps
        rows.append({"controller": name, "legs": len(legs), "finished": finished, "steps": steps,
                     "collision_steps": collisions, "ms_per_step": 1e3 * secs / max(steps, 1)})
    return rows


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true")
    ap.add_argument("--map", default="auto")
    a = ap.parse_args(argv)
    from vinepaper.experiments.baselines import follow_paths
    from vinepaper.experiments.benchmark import LEG_STEPS, plan_leg
    from vinepaper.experiments.controllers import mppi_settings
    from vinepaper.planners.following import pursuit
    from vinepaper.planners.mppi import MPPIParams, mppi_step
    from vinepaper.planners.tracking import TrackerParams
    from vinepaper.provenance import cpu
    from vinepaper.sim import metrics
    from vinepaper.sim.robot import RobotParams
    from vinepaper.sim.world import World

    limit = 200 if a.tiny else LEG_STEPS  # every controller gets the leg protocol's step limit
    mp = MPPIParams(samples=16) if a.tiny else MPPIParams(**mppi_settings())
    world = World(a.map)
    info = cpu()
    print(f"CPU: {info.get('model', '?')} ({info['isa']}); map {world.map_name}; MPPI K = {mp.samples}, H = "
          f"{mp.horizon}")
    legs = [(sc, k) for sc in world.tests for k in range(len(sc.waypoints) - 1)][: 1 if a.tiny else None]
    rows = []
    for name, start in (("tracker", lambda p, g, prm: pursuit(p, g, TrackerParams(torque_limit=prm.action_limit),
                                                                prm.robot)),
                        ("MPPI", lambda p, g, prm: mppi_step(p, g, mp, prm.robot, prm.dt))):
        steps = secs = finished = collisions = 0
        for sc, k in legs:
            pts, _ = plan_leg(sc.map.grid, sc.waypoints[k], sc.waypoints[k + 1])
            (run,), following = follow_paths(start, [pts], sc.map.grid, [sc.waypoints_m[k:k + 2]], max_steps=limit)
            secs += float(following.seconds[0])
            steps += len(run.actions)
            finished += run.finished
            collisions += metrics.route_metrics(sc.map.grid, run.states[:, :2]).collision_steps
        rows.append({"controller": name, "legs": len(legs), "finished": finished, "steps": steps,
                     "collision_steps": collisions, "ms_per_step": 1e3 * secs / max(steps, 1)})
    rows += agent_rows(legs, max_steps=limit)
    state = np.array([1.0, 1.0, np.pi / 2, 0, 0, 0, 0])
    ref = reference_update_ms(state, mp, RobotParams(), repeats=1)
    print(f"per control step: the tracker's and MPPI's control law on weighted A*'s path (planned apart); the agents' "
          f"policy, their own plan, the tracker's step and the MDP's step; every one in the episode loop, {limit} "
          "steps at most per leg")
    print(f"{'controller':<22} {'legs':>5} {'finished':>9} {'steps':>7} {'collision steps':>16} {'ms/step':>9}")
    for r in rows:
        print(f"{r['controller']:<22} {r['legs']:>5} {r['finished']:>9} {r['steps']:>7} {r['collision_steps']:>16} "
              f"{r['ms_per_step']:>9.2f}")
    mppi = next(r["ms_per_step"] for r in rows if r["controller"] == "MPPI")
    print(f"MPPI rollouts one sample at a time (reference): {ref:.1f} ms per control step; batched MPPI "
          f"{mppi:.2f} ms per step (planning included): {ref / mppi:.0f}x")
    return rows


if __name__ == "__main__":
    main()
