"""Planner wall time against plain references in the same run, on the aerial map:

* weighted A* across the whole 1600 x 882 map (far corners), against an A* whose open set is a full array scan
  (the authors' MATLAB style) — that reference needs minutes on the whole map, so it is timed for a fixed number
  of expansions and extrapolated per expansion (its cost per expansion does not depend on progress);
* CHOMP and STOMP at the paper's settings on one leg of test Scenario 1, against Python loops over points and
  rollouts (timed for a few iterations and extrapolated per iteration).

    python benchmarks/bench_planners.py            # full
    python benchmarks/bench_planners.py --tiny     # CI: small map, few iterations
    python benchmarks/bench_planners.py --write figures/timings   # also the table docs/results.md quotes

Prints a table; not a pass/fail gate. Targets: whole-map W-A* < 0.5 s, CHOMP and STOMP < 1 s each.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", help="a small synthetic map and few iterations (CI)")
    ap.add_argument("--write", default=None, metavar="DIR", help="also write planner_speed.csv / .md into DIR")
    args = ap.parse_args(argv)
    from vinepaper import measurements
    from vinepaper.provenance import cpu_line

    print(cpu_line())
    load = measurements.load_average()

    from vinepaper import planners
    from vinepaper.planners import reference
    from vinepaper.sim import terrain
    from vinepaper.sim.world import World

    planners.warmup()
    if args.tiny:
        grid = terrain.synthetic_vineyard((120, 160), seed=0).grid.astype(np.float64)
        free = np.argwhere(grid < 0.3)
        start, goal = tuple(int(v) for v in free[0]), tuple(int(v) for v in free[-1])
        leg_grid, leg = grid, (start, goal)
        ref_exp, it_chomp, it_stomp, ref_it = 200, 20, 5, 2
        label = "synthetic 120 x 160"
    else:
        world = World("aerial")
        grid = world.full_map.grid.astype(np.float64)
        start, goal = (640, 60), (60, 1540)
        scen = world.tests[0]
        leg_grid = scen.map.grid.astype(np.float64)
        leg = (tuple(int(v) for v in scen.waypoints[0]), tuple(int(v) for v in scen.waypoints[1]))
        ref_exp, it_chomp, it_stomp, ref_it = 1000, 1000, 200, 5
        label = "aerial 882 x 1600"

    rows = []
    t0 = time.perf_counter()
    res = planners.weighted_astar(grid, start, goal)
    t_wa = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, n = reference.astar_array_scan(grid, start, goal, max_expansions=ref_exp)
    t_ref = (time.perf_counter() - t0) / n * res.n_expanded
    rows.append((f"weighted A*, {label}, {start} -> {goal} ({res.n_expanded} expansions)", t_wa, t_ref, True))

    for name, fn, ref_fn, iters in (("CHOMP", planners.chomp, reference.chomp_loops, it_chomp),
                                    ("STOMP", planners.stomp, reference.stomp_loops, it_stomp)):
        t0 = time.perf_counter()
        fn(leg_grid, *leg, n_iter=iters)
        t_fast = time.perf_counter() - t0
        glist = leg_grid.tolist()
        t0 = time.perf_counter()
        ref_fn(glist, *leg, n_iter=ref_it)
        t_ref = (time.perf_counter() - t0) / ref_it * iters
        rows.append((f"{name}, {iters} iterations, one leg {leg[0]} -> {leg[1]}", t_fast, t_ref, True))

    print(f"vinepaper planner benchmark ({label}); references extrapolated per expansion / iteration")
    print(f"{'':72s} {'vinepaper [s]':>13s} {'reference [s]':>14s} {'speed-up':>9s}")
    for name, fast, ref, _ in rows:
        print(f"{name:72s} {fast:13.4f} {ref:14.2f} {ref / fast:8.0f}x")
    targets = "targets: whole-map W-A* < 0.5 s; CHOMP and STOMP < 1 s each at the paper's settings"
    print(targets)
    if args.write:
        from vinepaper.measurements import fixed, text, times

        figures = [{"what": name, "vinepaper_s": fast, "reference_s": ref, "speed_up": ref / fast}
                   for name, fast, ref, _ in rows]
        cols = [("what", "what", text), ("vinepaper_s", "vinepaper [s]", fixed(3)),
                ("reference_s", "reference [s]", fixed(2)), ("speed_up", "speed-up", times)]
        measurements.write(args.write, "planner_speed", figures, cols,
                           measurements.stamp("benchmarks/bench_planners.py", None, load) +
                           f"; {label}; references: an A* whose open set is a full array scan (the authors' MATLAB "
                           "style) and Python loops over points and rollouts, extrapolated per expansion / iteration",
                           note=targets[0].upper() + targets[1:] + ".")


if __name__ == "__main__":
    main()
