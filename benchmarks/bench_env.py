"""Environment throughput: robot-steps per second of the batched VecEnv at several batch sizes and of the
gymnasium env, against a plain per-robot Python loop that reads the window cell by cell (vinepaper.sim.reference,
the authors' MATLAB style), all in the same run on the same map.

    python benchmarks/bench_env.py                      # full sizes (1, 64, 1024 robots), ~2 s per figure
    python benchmarks/bench_env.py --seconds 0.2 --sizes 1 8   # tiny (CI keeps it working)
    python benchmarks/bench_env.py --write figures/timings     # also the table docs/results.md quotes

Actions are uniform random torques, so episodes are short (~45 steps) and auto-resets are included in the
figures, as in early training. Prints a table; it is not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np


def _timeit(fn, seconds: float) -> tuple[int, float]:
    fn()  # warm-up
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        el = time.perf_counter() - t0
        if el >= seconds:
            return n, el


def bench_vec(task, n_robots: int, seconds: float) -> float:
    from vinepaper.agents.vecenv import VineyardVecEnv

    vec = VineyardVecEnv(n_robots, task, seed=0)
    vec.reset()
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-10, 10, (n_robots, 4)) for _ in range(16)]
    k = [0]

    def one():
        vec.step(actions[k[0] % 16])
        k[0] += 1

    n, el = _timeit(one, seconds)
    return n * n_robots / el


def bench_transition_only(task, n_robots: int, seconds: float) -> float:
    """The pure ``mdp.transition`` without resets or SB3 bookkeeping (robots that end keep stepping)."""
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.sim import mdp

    vec = VineyardVecEnv(n_robots, task, seed=0)
    vec.reset()
    state = vec.state
    action = np.random.default_rng(0).uniform(-1, 1, (n_robots, 4))

    def one():
        mdp.transition(state, action, task.maps, vec.params, inplace=True)

    n, el = _timeit(one, seconds)
    return n * n_robots / el


def bench_gym(task, seconds: float, wrapped: bool) -> float:
    import gymnasium as gym

    import vinepaper

    env = gym.make(vinepaper.ENV_ID, map_source=task) if wrapped else vinepaper.sim.env.VineyardNavEnv(task)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-10, 10, (16, 4))
    k = [0]

    def one():
        _, _, term, trunc, _ = env.step(actions[k[0] % 16])
        k[0] += 1
        if term or trunc:
            env.reset()

    n, el = _timeit(one, seconds)
    return n / el


def bench_reference(task, n_robots: int, seconds: float) -> float:
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.sim.mdp import MDPParams
    from vinepaper.sim.reference import reference_step

    params = MDPParams()
    vec = VineyardVecEnv(n_robots, task, seed=0)
    vec.reset()
    s = vec.state
    grids = [seg.map.grid.tolist() for seg in task.segments]
    robots = [s.robot[i].tolist() for i in range(n_robots)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-10, 10, (n_robots, 4)).tolist()

    def one():
        for i in range(n_robots):
            new, _, _, reason, _ = reference_step(robots[i], actions[i], tuple(s.goal[i]), 1.0, 1, (0.0, 0.0),
                                                  grids[int(s.map_id[i])], params)
            robots[i] = new if reason == "none" else s.robot[i].tolist()

    n, el = _timeit(one, seconds)
    return n * n_robots / el


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per figure")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--map", default="auto", choices=("auto", "aerial", "synthetic"))
    ap.add_argument("--write", default=None, metavar="DIR", help="also write env_throughput.csv / .md into DIR")
    args = ap.parse_args(argv)
    from vinepaper.provenance import cpu_line

    print(cpu_line())

    from vinepaper.sim.env import make_task

    task = make_task(args.map)
    print(f"vinepaper env benchmark on {task.name}; {platform.processor() or platform.machine()}, "
          f"numpy {np.__version__}, {args.seconds:g} s per figure")
    from vinepaper import measurements

    load = measurements.load_average()
    ref = bench_reference(task, 64, args.seconds)
    rows = [("reference: per-robot Python loop, window cell by cell", ref)]
    for n in args.sizes:
        name = f"VineyardVecEnv, {n} robot{'s' * (n != 1)} (with auto-resets)"
        rows.append((name, bench_vec(task, n, args.seconds)))
    big = max(args.sizes)
    rows.append((f"mdp.transition alone, {big} robots (no resets)", bench_transition_only(task, big, args.seconds)))
    rows.append(("VineyardNavEnv (gymnasium, unwrapped)", bench_gym(task, args.seconds, wrapped=False)))
    rows.append(("gym.make(VineyardNav-v0) (with checker wrappers)", bench_gym(task, args.seconds, wrapped=True)))
    print(f"{'':58s} {'robot-steps/s':>14s} {'us/step':>9s} {'x reference':>12s}")
    for name, rate in rows:
        print(f"{name:58s} {rate:14,.0f} {1e6 / rate:9.3f} {rate / ref:12.1f}")
    targets = "targets: >= 1,000,000 robot-steps/s at 1024 robots; < 30 us per step of one gymnasium env"
    print(targets)
    if args.write:
        from vinepaper.measurements import fixed, text, times

        figures = [{"what": name, "robot_steps_per_s": rate, "us_per_robot_step": 1e6 / rate,
                    "vs_reference": rate / ref} for name, rate in rows]
        cols = [("what", "what", text), ("robot_steps_per_s", "robot-steps/s", fixed(0)),
                ("us_per_robot_step", "µs per robot-step", fixed(3)), ("vs_reference", "vs the reference", times)]
        measurements.write(args.write, "env_throughput", figures, cols,
                           measurements.stamp("benchmarks/bench_env.py", None, load) +
                           f"; map {task.name}, {args.seconds:g} s per figure, random torques with auto-resets; "
                           "the reference steps 64 robots",
                           note=targets[0].upper() + targets[1:] + ".")


if __name__ == "__main__":
    main()
