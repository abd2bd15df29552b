"""The ``vinepaper`` command: :func:`main` parses the command line
(:func:`vinepaper.experiments.cliparser.build_parser`, one function per subcommand's arguments) and runs the
subcommand's function of :data:`COMMANDS`."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments import runtables
from vinepaper.experiments.cliparser import build_parser
from vinepaper.sim.aerial import AerialMapUnavailable, MapError


def main(argv=None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args, extra)
    except (AerialMapUnavailable, MapError) as exc:  # the map, wherever a command needs it: one line with the fix
        print(f"vinepaper {args.command}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


def _train(args, extra) -> int:
    from vinepaper.config import ConfigError, key_values
    from vinepaper.experiments.training import TrainArgs, train

    fields = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainArgs)}
    try:
        fields["hyper"] = key_values(args.hyper, "--hyper")
        targs = TrainArgs(**fields)
    except (ConfigError, ValueError) as exc:  # a user error: one line, no traceback, nothing written
        print(f"vinepaper train: {exc}", file=sys.stderr)
        return 2
    from vinepaper.config import CheckpointError
    from vinepaper.experiments.training import TrainingInterrupted, resume_command
    try:
        print(f"run directory: {train(targs)}")
    except TrainingInterrupted as exc:
        print(f"vinepaper train: {exc}", file=sys.stderr)
        return 130
    except AerialMapUnavailable as exc:  # a missing map: one line with the fix
        print(f"vinepaper train: {str(exc).splitlines()[0]}; point ${paths.AERIAL_MAP_ENV} at the map file, "
              "or train on --map synthetic", file=sys.stderr)
        return 2
    except (ConfigError, MapError, CheckpointError) as exc:  # a refused resume, a corrupt map: one line
        print(f"vinepaper train: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vinepaper train: stopped. The last checkpoint is kept; resume with: {resume_command(targs)}",
              file=sys.stderr)
        return 130
    return 0


def _site(args, extra) -> int:
    import json

    from vinepaper.experiments.site import build_site, seeds_of

    build = paths.BUILD / args.profile
    notebooks = args.notebooks or build / "notebooks"
    try:
        seeds = seeds_of(notebooks) if args.seeds is None else json.loads(args.seeds)
        if not isinstance(seeds, dict):
            raise ValueError
    except ValueError:
        print(f'vinepaper site: --seeds takes JSON like {{"ppo": [0, 1]}}, got {args.seeds!r}', file=sys.stderr)
        return 2
    figures = args.figures or (paths.FIGURES if args.profile == "quick" else build / "figures")
    try:
        index = build_site(notebooks, figures, args.out or build / "site", profile=args.profile,
                           map_source=args.map_source, seeds=seeds, runs_dir=args.runs or paths.RUNS / args.profile)
    except FileNotFoundError as exc:
        print(f"vinepaper site: {exc}", file=sys.stderr)
        return 2
    print(index)
    return 0


def _drive(args, extra) -> int:
    from vinepaper.agents.registry import check_algo
    from vinepaper.config import ConfigError
    from vinepaper.experiments.steps import TABLES
    from vinepaper.profiles import load_profile
    run = paths.RunId(args.profile, args.algo, args.seed).dir(args.runs_dir)
    try:
        check_algo(args.algo)
        load_profile(args.profile)
        if not (run / paths.POLICY_FILE).exists() and args.runs_dir is None:
            committed = paths.PRETRAINED / args.profile / run.name
            table = TABLES[args.command]
            hint = (f"; a committed policy is in {committed}: --runs-dir {paths.PRETRAINED} drives it and writes "
                    f"its {table} there") if (committed / paths.POLICY_FILE).exists() else ""
            raise FileNotFoundError(f"{run} has no {paths.POLICY_FILE}: train it first (vinepaper train "
                                    f"{paths.RunId(args.profile, args.algo, args.seed).flags}){hint}")
        spec = runtables.get(args.command)
        spec.drive(run, args.algo, map_source=args.map_source, **spec.settings_for(load_profile(args.profile)))
    except (ValueError, ConfigError, FileNotFoundError) as exc:
        print(f"vinepaper {args.command}: {exc}", file=sys.stderr)
        return 2
    return 0


def _controllers(args, extra) -> int:
    from vinepaper.config import did_you_mean
    from vinepaper.experiments import controllers, controllertables
    from vinepaper.sim.world import World

    try:
        committed = controllers.committed()
        if args.name not in committed:
            raise ValueError(f"unknown committed controller {args.name!r}.{did_you_mean(args.name, committed)} Use "
                             f"one of {', '.join(committed)} (the others are driven where they are shown)")
        world = World("aerial")
        if not args.skip_validation:
            controllertables.validation_table(world, args.name, cores=args.cores, write=True)
        controllertables.benchmark_table(world, args.name, cores=args.cores, write=True)
    except ValueError as exc:
        print(f"vinepaper controllers: {exc}", file=sys.stderr)
        return 2
    return 0


def _convert_policy(args, extra) -> int:
    from vinepaper.agents.policyfile import import_sb3_zip

    if not Path(args.path).is_file():
        print(f"vinepaper convert-policy: no such file: {args.path}", file=sys.stderr)
        return 2
    if not args.trusted:
        print(f"{args.path}: converting a zip unpickles it, which can run code; add --trusted if you or "
              "vinepaper wrote it", file=sys.stderr)
        return 2
    print(f"{args.path} -> {import_sb3_zip(args.algo, args.path, args.out, trusted=True)}")
    return 0


def _verify(args, extra) -> int:
    from vinepaper.experiments import restamp

    if args.threads is not None:
        from vinepaper.experiments.training import set_threads

        try:
            set_threads(args.threads)
        except ValueError as e:
            print(f"vinepaper verify: {e}", file=sys.stderr)
            return 2
    try:
        return restamp.verify_command(args.profile, root=Path(args.root) if args.root else None,
                                      only=[r for r in (args.runs or "").split(",") if r] or None,
                                      all_legs=args.all_legs, benchmark=not args.no_benchmark, update=args.update,
                                      restamp=args.restamp, from_history=args.from_history, cores=args.cores)
    except (FileNotFoundError, restamp.RestampRefused) as e:
        print(f"vinepaper verify: {e}", file=sys.stderr)
        return 2


def _publish(args, extra) -> int:
    from vinepaper.experiments.pretrained import pretrained_dir, publish, same_policy

    root = Path(args.runs_dir or paths.RUNS) / args.profile
    pattern = paths.RunId.glob()
    found = sorted({p.parent for f in (paths.POLICY_FILE, "policy.zip") for p in root.glob(f"{pattern}/{f}")})
    if not found:
        print(f"no finished runs (with {paths.POLICY_FILE}) under {root}")
        return 1
    refused = 0
    for run in found:
        try:
            rid = paths.RunId.parse(args.profile, run.name)
        except ValueError:
            print(f"vinepaper publish: skipped {run}: not a run directory name (<algo>-seed<N>)", file=sys.stderr)
            refused += 1
            continue
        dst = pretrained_dir(args.profile, rid.algo, rid.seed, args.to)
        if not args.force and same_policy(run, dst):
            print(f"skipped {run}: already published in {dst} (the same policy; --force copies its files over)")
            continue
        try:
            dst = publish(run, dst)
        except FileNotFoundError as e:
            print(f"vinepaper publish: skipped {e}", file=sys.stderr)
            refused += 1
            continue
        print(f"{run} -> {dst}")
    return 2 if refused else 0


def _results(args, extra) -> int:
    from vinepaper.experiments.pipeline import run_pipeline
    from vinepaper.sim.aerial import resolve_map

    t0 = time.perf_counter()
    bad = [kv for kv in args.set if "=" not in kv]
    if bad:
        print(f"vinepaper results: --set takes KEY=VALUE, got {bad[0]!r}", file=sys.stderr)
        return 2
    from vinepaper.config import ConfigError
    from vinepaper.experiments.pipeline import snakemake_command

    try:  # every value checked before anything runs
        snakemake_command(profile=args.profile, map_source=args.map_source if args.map_source != "auto"
                          else "synthetic", cores=args.cores, out=args.build_dir, figures=args.figures_dir,
                          runs=args.runs_dir, seeds=args.seeds, algos=args.algos,
                          settings=dict(kv.split("=", 1) for kv in args.set))
    except (ValueError, ConfigError) as exc:
        print(f"vinepaper results: {exc}", file=sys.stderr)
        return 2
    resolved = resolve_map(args.map_source, download=not args.no_download, log=print)
    local = paths.aerial_map_path()
    if resolved == "aerial" and not (local and local.exists()):  # --no-download and no copy: nothing is started
        raise AerialMapUnavailable(f"aerial map {str(local or paths.AERIAL_MAP_CACHE)!r} does not exist: point "
                                   f"${paths.AERIAL_MAP_ENV} at the map file, or drop --no-download")
    how = "retraining every agent" if args.retrain else "pretrained policies where committed"
    print(f"profile {args.profile}, map {resolved}, {how}")
    try:
        rc = run_pipeline(profile=args.profile, map_source=resolved, retrain=args.retrain, cores=args.cores,
                          out=args.build_dir, figures=args.figures_dir, runs=args.runs_dir, seeds=args.seeds,
                          algos=args.algos, settings=dict(kv.split("=", 1) for kv in args.set), extra=extra)
    except RuntimeError as exc:  # another pipeline holds this directory
        print(f"vinepaper results: {exc}", file=sys.stderr)
        return 2
    if rc:
        print(f"the pipeline stopped (exit {rc}); finished steps are kept: run the same command to continue")
        return rc
    if {"-n", "--dry-run", "--dryrun"} & set(extra):
        print("dry run: nothing was executed")
    else:
        if args.profile == "quick" and args.figures_dir is None:  # the committed figures: the prose quotes them
            from vinepaper.analysis import prose

            for name in prose.DOCUMENTS:
                for src in prose.sync(paths.ROOT / name):
                    print(f"{name}: the block quoting {src} rewritten")
        print(f"all results up to date after {time.perf_counter() - t0:.0f} s")
    return 0


#: The subcommands, each one function of ``(args, extra) -> exit status``.
COMMANDS = {
    "train": _train,
    "site": _site,
    **{step: _drive for step in (runtables.BENCHMARK.step, *runtables.REGISTRY)},
    "controllers": _controllers,
    "convert-policy": _convert_policy,
    "verify": _verify,
    "publish": _publish,
    "results": _results,
}


if __name__ == "__main__":
    raise SystemExit(main())
