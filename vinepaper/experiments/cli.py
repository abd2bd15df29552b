"""Command line: ``vinepaper results`` regenerates every notebook, figure and table (the Snakemake pipeline);
``vinepaper train`` trains one agent for one seed."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments import runtables
from vinepaper.sim.aerial import MAP_CHOICES, AerialMapUnavailable, MapError


def build_parser() -> argparse.ArgumentParser:
    """The ``vinepaper`` command line: one subparser per subcommand of :data:`COMMANDS`."""
    from vinepaper import __version__
    from vinepaper.config import ConfigError
    from vinepaper.profiles import profile_names
    from vinepaper.vocabulary import PIPELINE_ALGOS

    try:  # the parser is built for every command, --version included: a broken profiles file must not stop it
        profiles = f"one of {', '.join(profile_names())} (data/profiles.json)"
    except ConfigError as exc:
        profiles = f"a profile of data/profiles.json ({exc})"

    def common(p, runs_dir=False):  # the arguments several subcommands share, said once
        p.add_argument("--profile", default="quick", help=f"{profiles}; default quick")
        if runs_dir:
            p.add_argument("--runs-dir", default=None, help="runs are under <runs-dir>/<profile>/ (default runs/)")

    parser = argparse.ArgumentParser(prog="vinepaper", description=__doc__)
    parser.add_argument("--version", action="version", version=f"vinepaper {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    res = sub.add_parser("results", help="regenerate every notebook, figure and table (the Snakemake pipeline)",
                         description="Run workflow/Snakefile: baselines, train[algo, seed] (or install the "
                         "committed pretrained policies), evaluate[algo, seed], results. Only missing or "
                         "out-of-date steps run. Arguments after -- go to snakemake (e.g. -- --executor "
                         "slurm, -- --dry-run).")
    common(res)
    res.add_argument("--map", dest="map_source", choices=MAP_CHOICES, default="auto",
                     help="auto: the aerial map if it is available or can be downloaded, else synthetic")
    res.add_argument("--no-download", action="store_true", help="never try to download the aerial map")
    res.add_argument("--retrain", action="store_true",
                     help="train every agent instead of installing the committed pretrained policies")
    res.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    res.add_argument("--seeds", type=lambda v: [x for x in v.split(",") if x], default=None,
                     help="comma-separated subset of the profile's seeds")
    res.add_argument("--algos", type=lambda v: [x for x in v.split(",") if x], default=None,
                     help=f"comma-separated, default {','.join(PIPELINE_ALGOS)} (those the profile has budgets for)")
    res.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="more workflow config, e.g. --set seeds_td3=0,1 (see workflow/Snakefile)")
    res.add_argument("--figures-dir", default=None, help="default figures/ (quick) or build/<profile>/figures")
    res.add_argument("--build-dir", default=None, help="executed notebooks (default build/<profile>)")
    res.add_argument("--runs-dir", default=None, help="run directories go under <runs-dir>/<profile>/ (default runs/)")
    pub = sub.add_parser("publish", help="copy finished runs' weights, logs and evaluations into pretrained/")
    common(pub, runs_dir=True)
    pub.add_argument("--to", default=None, help="default pretrained/ (files go to <to>/<profile>/<run>/)")
    pub.add_argument("--force", action="store_true", help="copy a run's files over a published copy of the same "
                     "policy too (by default such a run is skipped: its committed results may be newer)")
    cv = sub.add_parser("convert-policy", help="convert a trusted SB3-style policy zip into a policy.safetensors",
                        description="Reading a zip unpickles what it holds, which can run code: convert only zips "
                        "you or vinepaper wrote. The converted policy is checked to act exactly as the zip's.")
    cv.add_argument("path", help="the policy.zip")
    cv.add_argument("--algo", required=True, help="the algorithm that wrote it (ppo, sac, td3, ...)")
    cv.add_argument("--out", default=None, help="default: policy.safetensors beside the zip")
    cv.add_argument("--trusted", action="store_true", help="say that you trust the file (required)")
    ct = sub.add_parser("controllers", help="drive an agent-free controller (MPPI) over the validation legs and the "
                        "benchmark; writes its committed tables",
                        description="MPPI's candidate settings over every validation leg (where its settings are "
                        "chosen: most legs finished, then fewest collision steps), then the chosen settings over every "
                        "benchmark leg; writes pretrained/controllers/<name>-validation.csv.gz and "
                        "<name>-benchmark.csv.gz. Needs the aerial map.")
    ct.add_argument("--name", default="mppi", help="the controller (default mppi)")
    ct.add_argument("--cores", type=int, default=1, help="processes driving at a time (default 1)")
    ct.add_argument("--skip-validation", action="store_true", help="keep the committed validation table")
    st = sub.add_parser("site", help="render executed notebooks and figures into a static site (vinepaper results "
                        "does it itself)", description="Every executed notebook as a page with its figures, "
                        "Table 1, the findings and the figures, each page stamped with profile, map and seeds.")
    common(st)
    st.add_argument("--map", dest="map_source", default="aerial", help="the map the results used (for the stamp)")
    st.add_argument("--seeds", default=None, help='JSON {"algo": [seeds]} for the stamp (default: the executed '
                    "training notebooks' agents and seeds)")
    st.add_argument("--notebooks", default=None, help="executed notebooks (default build/<profile>/notebooks)")
    st.add_argument("--figures", default=None, help="default figures/ (quick) or build/<profile>/figures")
    st.add_argument("--out", default=None, help="default build/<profile>/site")
    st.add_argument("--runs", default=None, help="the profile's run directories, for the page of every run "
                    "(default runs/<profile>)")
    for t in (runtables.BENCHMARK, *runtables.REGISTRY.values()):
        bm = sub.add_parser(t.step, help=t.help, description=t.description)
        bm.add_argument("--algo", required=True)
        bm.add_argument("--seed", type=int, required=True)
        common(bm, runs_dir=True)
        bm.add_argument("--map", dest="map_source", choices=MAP_CHOICES, default="auto")
    vf = sub.add_parser("verify", help="re-derive committed results from committed weights and report differences",
                        description="Evaluate every committed run of a profile again (the test evaluation, bit for "
                        "bit, and a sample of its benchmark legs; every leg with --all) and report per file: same, "
                        "or the first differing field with both values. rc 0: no difference; 1: differences; "
                        "2: missing or refused files.")
    common(vf)
    vf.add_argument("--all", dest="all_legs", action="store_true", help="drive every benchmark leg, not a sample")
    vf.add_argument("--runs", default=None, help="comma-separated run names (e.g. sac-seed0,ppo-seed3); default all")
    vf.add_argument("--no-benchmark", action="store_true", help="check the test evaluations only")
    vf.add_argument("--threads", type=int, default=None, help="torch and numba threads (results do not depend on it)")
    vf.add_argument("--root", default=None, help="where the committed runs are (default pretrained/)")
    vf.add_argument("--update", action="store_true", help="write the runs' evaluations and leg tables again with "
                    "this code (after an intended change of the evaluation), then verify them")
    vf.add_argument("--restamp", action="store_true", help="where every check is the same, record this commit and the "
                    "files' hashes as what re-derives the result (after a change that moves no number; the pipeline "
                    "then installs the committed results instead of computing them again); leg tables only with --all")
    vf.add_argument("--from-history", action="store_true", help="with --restamp: drive nothing; where a step now reads "
                    "a file a result did not record, record it if git shows it the same at the result's commit")
    tr = sub.add_parser("train", help="train one agent for one seed under a profile (data/profiles.json)",
                        description="Train one agent for one seed; rerunning the same command resumes it exactly.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    from vinepaper.agents.registry import ALGOS
    from vinepaper.experiments.training import TrainArgs, field_help

    helps = field_help(TrainArgs)  # the choices are named, not enforced here: TrainArgs' messages suggest the fix
    helps["algo"] = f"one of {', '.join(ALGOS)}"
    helps["profile"] = profiles
    # the defaults as declared (building TrainArgs() would read data/profiles.json, which may be broken)
    for name, default in ((f.name, f.default) for f in dataclasses.fields(TrainArgs)):
        flag = "--" + name.replace("_", "-")
        kw = {"default": default, "help": helps.get(name, "")}
        if name == "hyper":
            tr.add_argument(flag, action="append", metavar="KEY=VALUE", default=None,
                            help="a hyperparameter over the profile's, checked before anything runs (repeatable; "
                            "the value is read as JSON, else as text): --hyper learning_rate=1e-4 --hyper "
                            "batch_size=512")
        elif isinstance(default, bool):
            tr.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        elif name == "map_source":
            tr.add_argument("--map", flag, dest=name, choices=MAP_CHOICES, **kw)
        else:
            kind = int if name in ("seed", "n_envs", "total_timesteps", "threads") else str
            tr.add_argument(flag, type=kind, **kw)
    return parser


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
    from vinepaper.experiments import controllers, controllertables
    from vinepaper.sim.world import World

    try:
        if args.name not in controllers.CONTROLLERS or not controllers.CONTROLLERS[args.name].committed:
            committed = [n for n, c in controllers.CONTROLLERS.items() if c.committed]
            raise ValueError(f"unknown committed controller {args.name!r}: one of {', '.join(committed)}"
                             " (the others are driven where they are shown)")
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
                                      restamp=args.restamp, from_history=args.from_history)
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
