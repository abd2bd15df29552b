"""The probability-of-improvement matrix with its stratified bootstrap intervals (notebook 06's statistics):
vinepaper's vectorised bootstrap (``stats.poi_with_ci``) against rliable's ``get_interval_estimates`` over SciPy's
Mann-Whitney test, the plain reference, on the same scores in the same run.

    python benchmarks/bench_stats.py                    # 5 agents x 10 seeds x 2 scenarios, 2000 reps
    python benchmarks/bench_stats.py --reps 50          # tiny (CI)

Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agents", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--tasks", type=int, default=2)
    ap.add_argument("--reps", type=int, default=2000)
    args = ap.parse_args(argv)
    from rliable import library, metrics

    from vinepaper.analysis import stats
    from vinepaper.provenance import cpu_line

    print(cpu_line())
    rng = np.random.default_rng(0)
    scores = {f"a{i}": rng.normal(loc=0.2 * i, size=(args.seeds, args.tasks)) for i in range(args.agents)}
    pairs = {f"{a},{b}": (-scores[a], -scores[b]) for a in scores for b in scores if a != b}
    t0 = time.perf_counter()
    ours = stats.improvement_matrix(scores, reps=args.reps)
    t_ours = time.perf_counter() - t0
    np.random.seed(0)  # noqa: NPY002
    t0 = time.perf_counter()
    _, ci = library.get_interval_estimates(pairs, metrics.probability_of_improvement, reps=args.reps)
    t_ref = time.perf_counter() - t0
    widest = max(max(abs(r["lo"] - float(ci[f"{r['x']},{r['y']}"][0, 0])),
                     abs(r["hi"] - float(ci[f"{r['x']},{r['y']}"][1, 0]))) for r in ours)
    print(f"{len(pairs)} ordered pairs, {args.seeds} seeds x {args.tasks} tasks, {args.reps} bootstrap reps")
    print(f"{'':28s} {'wall (s)':>9s}")
    print(f"{'rliable (reference)':28s} {t_ref:9.3f}")
    print(f"{'vinepaper, vectorised':28s} {t_ours:9.3f}")
    print(f"speed-up: {t_ref / max(t_ours, 1e-9):.0f}x; largest difference of an interval end: {widest:.3f} "
          "(two bootstraps, two random streams)")


if __name__ == "__main__":
    main()
