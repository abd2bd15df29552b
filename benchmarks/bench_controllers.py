"""Compute per control step of the path-following controllers: the pure-pursuit tracker and MPPI, on every leg of
the two test scenarios (weighted A* paths), beside a plain reference for MPPI's rollouts: the same K x H robot
steps one sample at a time in a Python loop.

    python benchmarks/bench_controllers.py              # every test leg, MPPI's default settings
    python benchmarks/bench_controllers.py --tiny       # one leg, 16 samples (CI)

Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import time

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


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true")
    ap.add_argument("--map", default="auto")
    a = ap.parse_args(argv)
    from vinepaper.experiments.benchmark import plan_leg
    from vinepaper.planners.mppi import MPPIParams, mppi_path
    from vinepaper.planners.tracking import track_path
    from vinepaper.provenance import cpu
    from vinepaper.sim import metrics
    from vinepaper.sim.robot import RobotParams
    from vinepaper.sim.world import World

    mp = MPPIParams(samples=16, max_steps=200) if a.tiny else MPPIParams()
    world = World(a.map)
    info = cpu()
    print(f"CPU: {info.get('model', '?')} ({info['isa']}); map {world.map_name}; MPPI K = {mp.samples}, H = "
          f"{mp.horizon}")
    legs = [(sc, k) for sc in world.tests for k in range(len(sc.waypoints) - 1)][: 1 if a.tiny else None]
    rows = []
    for name, drive in (("tracker", lambda p, g: track_path(p, grid=g)),
                        ("MPPI", lambda p, g: mppi_path(p, grid=g, params=mp))):
        steps = secs = finished = collisions = 0
        for sc, k in legs:
            pts, _ = plan_leg(sc.map.grid, sc.waypoints[k], sc.waypoints[k + 1])
            t0 = time.perf_counter()
            run = drive(pts, sc.map.grid)
            secs += time.perf_counter() - t0
            steps += run.n_steps
            finished += run.reached
            collisions += metrics.route_metrics(sc.map.grid, run.points).collision_steps
        rows.append({"controller": name, "legs": len(legs), "finished": finished, "steps": steps,
                     "collision_steps": collisions, "ms_per_step": 1e3 * secs / max(steps, 1)})
    state = np.array([1.0, 1.0, np.pi / 2, 0, 0, 0, 0])
    ref = reference_update_ms(state, mp, RobotParams(), repeats=1)
    print(f"{'controller':<10} {'legs':>5} {'finished':>9} {'steps':>7} {'collision steps':>16} {'ms/step':>9}")
    for r in rows:
        print(f"{r['controller']:<10} {r['legs']:>5} {r['finished']:>9} {r['steps']:>7} {r['collision_steps']:>16} "
              f"{r['ms_per_step']:>9.2f}")
    mppi = rows[-1]["ms_per_step"]
    print(f"MPPI rollouts one sample at a time (reference): {ref:.1f} ms per control step; batched MPPI "
          f"{mppi:.2f} ms per step (planning included): {ref / mppi:.0f}x")
    return rows


if __name__ == "__main__":
    main()
