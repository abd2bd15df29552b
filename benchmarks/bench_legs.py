"""The scenario benchmark's leg protocol: all legs in one batched loop against one rollout per leg, same run.

Both drive the same legs with the same policy for the same steps: the batched loop
(:func:`vinepaper.experiments.benchmark.run_legs`: one batched MDP step and one batched policy call per control
step for every leg at once) and the plain reference, :func:`vinepaper.experiments.evaluation.rollout` per leg
(the test protocol's single-robot loop). Prints legs/s and leg-steps/s with the ratio; not a pass/fail gate.

    python benchmarks/bench_legs.py                 # synthetic benchmark, scripted and committed agents
    python benchmarks/bench_legs.py --tiny          # CI: 3 scenarios, 200 steps, scripted only
    python benchmarks/bench_legs.py --write figures/timings   # also the table docs/results.md quotes
"""

from __future__ import annotations

import argparse
import time


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", help="3 scenarios, 200 steps, the scripted policy (CI)")
    ap.add_argument("--steps", type=int, default=1000, help="the legs' step limit")
    ap.add_argument("--agents", nargs="*", default=["ppo", "sac"], help="committed quick agents (seed 0) to time")
    ap.add_argument("--write", default=None, metavar="DIR", help="also write leg_protocol_speed.csv / .md into DIR")
    args = ap.parse_args(argv)
    from vinepaper import measurements
    from vinepaper.provenance import cpu_line

    print(cpu_line())
    load = measurements.load_average()

    import numpy as np
    import torch

    from vinepaper.agents.scripted import ScriptedAgent
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments.evaluation import rollout
    from vinepaper.sim.benchmark import load_benchmark

    torch.set_num_threads(1)
    scen = load_benchmark(kinds=("synthetic",))
    steps = args.steps
    policies = {"scripted heading controller": ScriptedAgent()}
    if args.tiny:
        scen, steps = scen[:3], 200
    else:
        from vinepaper.experiments.pretrained import available, load_pretrained

        for a in args.agents:
            if available("quick", a, 0):
                policies[f"{a} (quick, seed 0)"] = load_pretrained(a, 0)
    n_legs = sum(s.n_legs for s in scen)
    print(f"{len(scen)} synthetic benchmark scenarios, {n_legs} legs, step limit {steps}, 1 thread")
    print(f"{'policy':34s} {'reference legs/s':>17s} {'batched legs/s':>15s} {'leg-steps/s':>12s} {'speed-up':>9s}")
    rows = []
    for name, pol in policies.items():
        t0 = time.perf_counter()
        ref_steps = 0
        for sc in scen:
            for k in range(sc.n_legs):
                tr = rollout(pol, sc.map.grid, sc.waypoints_m[k:k + 2], max_steps=steps)
                ref_steps += len(tr)
        t_ref = time.perf_counter() - t0
        t0 = time.perf_counter()
        runs = eb.run_legs(pol, scen, "raw", max_steps=steps)
        t_bat = time.perf_counter() - t0
        bat_steps = int(np.sum([len(r.points) - 1 for r in runs]))
        print(f"{name:34s} {n_legs / t_ref:17.1f} {n_legs / t_bat:15.1f} {bat_steps / t_bat:12,.0f} "
              f"{t_ref / t_bat:8.1f}x")
        rows.append({"policy": name, "reference_legs_per_s": n_legs / t_ref, "batched_legs_per_s": n_legs / t_bat,
                     "leg_steps_per_s": bat_steps / t_bat, "speed_up": t_ref / t_bat})
    if args.write:
        from vinepaper.measurements import fixed, text, times

        cols = [("policy", "policy", text), ("reference_legs_per_s", "one rollout per leg: legs/s", fixed(1)),
                ("batched_legs_per_s", "all legs at once: legs/s", fixed(1)),
                ("leg_steps_per_s", "leg-steps/s", fixed(0)), ("speed_up", "speed-up", times)]
        measurements.write(args.write, "leg_protocol_speed", rows, cols,
                           measurements.stamp("benchmarks/bench_legs.py", 1, load)
                           + f"; {len(scen)} synthetic benchmark scenarios, {n_legs} legs, step limit {steps}")


if __name__ == "__main__":
    main()
