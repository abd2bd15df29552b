"""RecurrentPPO's training speed: env steps per second of ``recurrent_ppo`` as vinepaper builds it (its LSTM run
over whole sequences in training, vinepaper.agents.lstmpolicy) against the same agent with sb3-contrib's
step-by-step LSTM pass, in the same run, from the same seed, with the quick profile's settings (16 robots, a
3,000-step horizon, mini-batches of 512, 10 epochs), and how far apart their weights end.

    python benchmarks/bench_recurrent_ppo.py                    # 2 updates (6,000 env steps) each
    python benchmarks/bench_recurrent_ppo.py --updates 1 --n-envs 2 --horizon 64   # tiny (CI keeps it working)
    python benchmarks/bench_recurrent_ppo.py --write figures/timings   # also the table docs/training.md quotes
    python benchmarks/bench_recurrent_ppo.py --rounds 2          # each timed twice, in the order A B B A; the best

One thread (as the training campaign runs). Before anything is timed, a tiny run of each warms up what both pay
once (the simulator's compiled kernels, torch's first calls), so neither side is charged for it; with --rounds the
order alternates, so neither side always runs first. Prints a table; it is not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import time


def timed(sequence_pass: bool, *, updates: int, n_envs: int, horizon: int, map_source: str):
    """(env steps per second, seconds per update, the policy's weights) of ``updates`` PPO updates."""
    import torch

    from vinepaper.agents import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(n_envs, map_source, seed=0)
    model = make_agent("recurrent_ppo", env, {"horizon": horizon}, seed=0, device="cpu")
    if not sequence_pass:  # the same agent, the same initial weights, with sb3-contrib's own LSTM pass
        vars(model.policy).pop("_process_sequence")
    steps = model.n_steps * n_envs * updates
    t0 = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - t0
    return steps / seconds, seconds / updates, torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=2, help="PPO updates timed per figure")
    ap.add_argument("--n-envs", type=int, default=16, help="robots (the quick profile's 16)")
    ap.add_argument("--horizon", type=int, default=3000, help="transitions per update, over all robots")
    ap.add_argument("--map", default="synthetic", choices=("auto", "aerial", "synthetic"))
    ap.add_argument("--rounds", type=int, default=1, help="times each figure is measured (order alternating); the best")
    ap.add_argument("--write", default=None, metavar="DIR", help="also write recurrent_ppo_speed.csv / .md into DIR")
    args = ap.parse_args(argv)
    import torch

    from vinepaper import measurements
    from vinepaper.provenance import cpu_line

    torch.set_num_threads(1)
    print(cpu_line())
    load = measurements.load_average()
    kw = {"updates": args.updates, "n_envs": args.n_envs, "horizon": args.horizon, "map_source": args.map}
    if args.rounds < 1:
        ap.error(f"--rounds must be at least 1 (got {args.rounds})")
    for sequence_pass in (False, True):  # warm-up, not timed
        timed(sequence_pass, updates=1, n_envs=2, horizon=64, map_source=args.map)
    best = {}
    for i in range(args.rounds):
        for sequence_pass in ((False, True) if i % 2 == 0 else (True, False)):
            result = timed(sequence_pass, **kw)
            if sequence_pass not in best or result[0] > best[sequence_pass][0]:
                best[sequence_pass] = result
    (loop_rate, loop_update, loop_w), (rate, per_update, w) = best[False], best[True]
    apart = float((w - loop_w).abs().max())
    rows = [{"what": "sb3-contrib's LSTM pass, step by step (reference)", "env_steps_per_s": loop_rate,
             "s_per_update": loop_update, "vs_reference": 1.0},
            {"what": "whole sequences at once (vinepaper's recurrent_ppo)", "env_steps_per_s": rate,
             "s_per_update": per_update, "vs_reference": rate / loop_rate}]
    print(f"{'':55s} {'env steps/s':>12s} {'s/update':>9s} {'x reference':>12s}")
    for r in rows:
        print(f"{r['what']:55s} {r['env_steps_per_s']:12,.0f} {r['s_per_update']:9.2f} {r['vs_reference']:12.2f}")
    note = f"After {args.updates} update(s) from the same seed the two policies' weights differ by at most {apart:.1e}."
    print(note)
    if args.write:
        from vinepaper.measurements import fixed, text, times

        cols = [("what", "LSTM pass in training", text), ("env_steps_per_s", "env steps/s", fixed(0)),
                ("s_per_update", "s per update", fixed(2)), ("vs_reference", "vs the reference", times)]
        measurements.write(args.write, "recurrent_ppo_speed", rows, cols,
                           measurements.stamp("benchmarks/bench_recurrent_ppo.py", 1, load) +
                           f"; {args.n_envs} robots on the {args.map} map, horizon {args.horizon}, "
                           f"{args.updates} update(s) per figure, best of {args.rounds}", note=note)


if __name__ == "__main__":
    main()
