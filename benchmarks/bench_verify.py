"""What re-deriving the committed results costs: ``vinepaper verify`` on a sample of committed runs (one per agent
family, the test evaluation bit for bit and the default sample of benchmark legs), beside the same runs' evaluation
alone (the plain reference: what notebook 05 computes).

    python benchmarks/bench_verify.py                  # quick profile: ppo-seed0, sac-seed0, td3_bc-seed0
    python benchmarks/bench_verify.py --runs ppo-seed0 --no-benchmark   # tiny (CI)

Needs the aerial map for the committed quick runs. Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import time


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--runs", default="ppo-seed0,sac-seed0,td3_bc-seed0", help="comma-separated committed runs")
    ap.add_argument("--no-benchmark", action="store_true", help="the test evaluations only")
    ap.add_argument("--root", default=None, help="where the committed runs are (default pretrained/)")
    args = ap.parse_args(argv)
    from pathlib import Path

    from vinepaper.experiments.evaluation import evaluate_run
    from vinepaper.experiments.training import set_threads
    from vinepaper.experiments.verify import committed_runs, needs_aerial, verify_profile
    from vinepaper.provenance import cpu_line
    from vinepaper.sim.world import World

    print(cpu_line())
    set_threads(1)
    root = Path(args.root) if args.root else None
    runs = committed_runs(args.profile, root, args.runs.split(","))
    world = World("aerial" if needs_aerial(runs) else "synthetic")
    print(f"verify sample: profile {args.profile}, runs {args.runs}, "
          f"{'evaluations only' if args.no_benchmark else 'evaluations + sampled legs'}, 1 thread")
    print(f"{'run':16s} {'evaluate (s)':>13s} {'verify (s)':>11s} {'verify / evaluate':>18s} {'verdicts':>9s}")
    total_e = total_v = 0.0
    for run in runs:
        algo = run.name.rsplit("-seed", 1)[0]
        t0 = time.perf_counter()
        evaluate_run(run, algo, write=False, world=world)
        t_eval = time.perf_counter() - t0
        t0 = time.perf_counter()
        checks = verify_profile(args.profile, root=root, only=[run.name], benchmark=not args.no_benchmark,
                                log=lambda _: None)
        t_ver = time.perf_counter() - t0
        same = sum(c.status == "same" for c in checks)
        total_e, total_v = total_e + t_eval, total_v + t_ver
        print(f"{run.name:16s} {t_eval:13.1f} {t_ver:11.1f} {t_ver / t_eval:18.2f} {same:>4d}/{len(checks):<4d}")
    print(f"{'all':16s} {total_e:13.1f} {total_v:11.1f} {total_v / max(total_e, 1e-9):18.2f}")


if __name__ == "__main__":
    main()
