"""What ``vinepaper results`` costs on a fresh clone: the wall time, the steps it ran by rule, whether it left the
clone as it found it (``git status --porcelain``), and what it plans after every committed file is touched.

    python benchmarks/bench_pipeline.py                         # quick profile, aerial map (needs the map)
    python benchmarks/bench_pipeline.py --dry-run               # plan only: what a fresh clone would run (CI)
    python benchmarks/bench_pipeline.py --record                # also write figures/timings/regeneration.md

``--record`` keeps one row per profile and map in ``figures/timings/regeneration.csv`` / ``.md`` (the README quotes
the table): the wall time of a fresh clone's regeneration on this machine's CPU, with what it ran.

The clone is ``git clone`` of this repository's HEAD, run with this environment's Python and the clone's own
package first on the path. The plain reference, in the same run, is the notebooks' own execution times (the
``done in`` lines of each step): the pipeline's wall time against their sum says what the workflow adds (below 1:
two steps at once). Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def jobs_by_rule(log: str) -> dict[str, int]:
    """The first ``Job stats`` table of a Snakemake log, ``{rule: count}`` (empty when nothing was to be done)."""
    if "Job stats:" not in log:
        return {}
    table = log[log.index("Job stats:"):].split("\n\n", 1)[0]
    return {m[1]: int(m[2]) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M) if m[1] not in ("total", "job")}


def results(clone: Path, env: dict, profile: str, map_source: str, *extra: str) -> tuple[float, str, int]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "vinepaper.experiments.cli", "results", "--profile", profile,
                        "--map", map_source, *extra], cwd=clone, env=env, capture_output=True, text=True)
    return time.perf_counter() - t0, p.stdout + p.stderr, p.returncode


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--map", dest="map_source", default="aerial")
    ap.add_argument("--dry-run", action="store_true", help="plan only (seconds): the steps a fresh clone would run")
    ap.add_argument("--keep", default=None, help="make the clone here and keep it (default: a temporary folder)")
    ap.add_argument("--record", action="store_true", help="write the row into figures/timings/regeneration.md")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from vinepaper.provenance import cpu_line

    print(cpu_line())
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(args.keep or Path(tmp) / "clone")
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True,
                              text=True).stdout.strip()
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        env.update(PYTHONPATH=str(clone), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
        print(f"fresh clone of {head}: vinepaper results --profile {args.profile} --map {args.map_source}"
              + (" (dry run)" if args.dry_run else ""))
        wall, log, rc = results(clone, env, args.profile, args.map_source,
                                *(["--", "--dry-run"] if args.dry_run else []))
        jobs = jobs_by_rule(log)
        why = [line for line in log.splitlines() if line.startswith("vinepaper: ")]
        print(f"  rc {rc}, {wall:.1f} s wall; steps: {jobs or 'none'}")
        if rc:
            print("  the pipeline failed; its log ends:\n" + "\n".join("    " + x for x in log.splitlines()[-15:]))
            return
        for line in why:
            print("  " + line[:300])
        computed = {k: v for k, v in jobs.items() if k in ("train", "evaluate", "benchmark")}
        print(f"  training, evaluation or benchmark steps: {sum(computed.values())} {computed or ''}")
        if args.dry_run:
            return
        notebooks = [float(x) for x in re.findall(r"done in ([0-9.]+) s ->", log)]
        status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True).stdout
        print(f"  notebooks executed: {len(notebooks)}, {sum(notebooks):.1f} s together; wall / their sum: "
              f"{wall / max(sum(notebooks), 1e-9):.2f}")
        print(f"  git status --porcelain: {len(status.splitlines())} line(s)")
        for line in status.splitlines()[:20]:
            print("    " + line)
        later = time.time() + 60
        tracked = subprocess.run(["git", "ls-files", "-z"], cwd=clone, capture_output=True).stdout.decode()
        for rel in filter(None, tracked.split("\0")):
            os.utime(clone / rel, (later, later))
        wall2, log2, rc2 = results(clone, env, args.profile, args.map_source, "--", "--dry-run")
        print(f"  every committed file touched, then a dry run: rc {rc2}, {wall2:.1f} s; steps: "
              f"{jobs_by_rule(log2) or 'none'}")
        if args.record:
            print(f"  recorded in {record(args.profile, args.map_source, wall, jobs, notebooks, status, head)}")


def record(profile: str, map_source: str, wall: float, jobs: dict, notebooks: list, status: str, head: str,
           figures_dir: Path = ROOT / "figures") -> Path:
    """Put this regeneration's row into ``figures/timings/regeneration.csv`` and ``.md`` (one row per profile and
    map: a new measurement replaces the old one); returns the Markdown file."""
    import pandas as pd

    from vinepaper.analysis.tables import TIMINGS, save_timings

    path = figures_dir / TIMINGS / "regeneration.csv"
    old = pd.read_csv(path) if path.exists() else pd.DataFrame()
    row = {"profile": profile, "map": map_source, "wall s": round(wall), "steps run": sum(jobs.values()),
           "trainings, evaluations, benchmarks": sum(v for k, v in jobs.items() if k in ("train", "evaluate",
                                                                                     "benchmark")),
           "notebooks executed": len(notebooks), "files changed": len(status.splitlines()), "commit": head}
    if len(old):
        old = old[~((old["profile"] == profile) & (old["map"] == map_source))]
    df = pd.concat([old, pd.DataFrame([row])], ignore_index=True).sort_values(["profile", "map"])
    save_timings(df, "regeneration", figures_dir, note="A fresh clone's `vinepaper results` (one thread per step; "
                 "`python benchmarks/bench_pipeline.py --record` measures it)")
    return figures_dir / TIMINGS / "regeneration.md"


if __name__ == "__main__":
    main()
