"""Command line: ``vinepaper results`` regenerates every notebook, figure and table."""

from __future__ import annotations

import argparse
import time


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vinepaper", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    res = sub.add_parser("results", help="execute every notebook with papermill; figures go to figures/")
    res.add_argument("--map", choices=("auto", "aerial", "synthetic"), default="auto",
                     help="auto: the aerial map if it is available or can be downloaded, else synthetic")
    res.add_argument("--no-download", action="store_true", help="never try to download the aerial map")
    res.add_argument("--notebooks", nargs="*", default=None, help="notebook stems to run (default: all)")
    res.add_argument("--figures-dir", default=None)
    res.add_argument("--build-dir", default=None)
    tr = sub.add_parser("train", help="train one agent for one seed under a profile (data/profiles.json)")
    from .training import TrainArgs

    for name, default in TrainArgs().__dict__.items():
        flag = "--" + name.replace("_", "-")
        if isinstance(default, bool):
            tr.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        else:
            kind = int if name in ("seed", "n_envs", "total_timesteps") else str
            tr.add_argument(flag, type=kind, default=default)
    args = parser.parse_args(argv)

    if args.command == "train":
        from .training import train

        fields = {k: getattr(args, k) for k in TrainArgs().__dict__}
        print(f"run directory: {train(TrainArgs(**fields))}")
        return 0

    if args.command == "results":
        from .pipeline import NOTEBOOKS, run_notebooks

        t0 = time.perf_counter()
        run_notebooks(args.notebooks or NOTEBOOKS, map=args.map, download=not args.no_download,
                      figures_dir=args.figures_dir, build_dir=args.build_dir)
        print(f"all results regenerated in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
