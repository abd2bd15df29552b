"""The ``vinepaper`` command line's arguments: one function per subcommand adds its subparser (:data:`PARSERS`,
in the order ``vinepaper --help`` lists them); :func:`build_parser` puts them together. What each subcommand does
is :data:`vinepaper.experiments.cli.COMMANDS`."""

from __future__ import annotations

import argparse
import dataclasses
import os

from vinepaper.experiments import runtables
from vinepaper.sim.aerial import MAP_CHOICES

#: What ``vinepaper --help`` says first.
DESCRIPTION = ("Command line: ``vinepaper results`` regenerates every notebook, figure and table (the Snakemake "
               "pipeline);\n``vinepaper train`` trains one agent for one seed.")


def _profile_parser(sub, name: str, profiles: str, *, runs_dir: bool = False, **kwargs):
    """A subcommand that works on one profile's runs, with the arguments they share said once: ``--profile`` (and
    ``--runs-dir``); ``kwargs`` go to ``add_parser`` (help, description)."""
    p = sub.add_parser(name, **kwargs)
    p.add_argument("--profile", default="quick", help=f"{profiles}; default quick")
    if runs_dir:
        p.add_argument("--runs-dir", default=None, help="runs are under <runs-dir>/<profile>/ (default runs/)")
    return p


def _results_parser(sub, profiles: str) -> None:
    from vinepaper.vocabulary import PIPELINE_ALGOS

    res = _profile_parser(sub, "results", profiles,
                          help="regenerate every notebook, figure and table (the Snakemake pipeline)",
                          description="Run workflow/Snakefile: baselines, train[algo, seed] (or install the "
                          "committed pretrained policies), evaluate[algo, seed], results. Only missing or "
                          "out-of-date steps run. Arguments after -- go to snakemake (e.g. -- --executor "
                          "slurm, -- --dry-run).")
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


def _publish_parser(sub, profiles: str) -> None:
    pub = _profile_parser(sub, "publish", profiles, runs_dir=True,
                          help="copy finished runs' weights, logs and evaluations into pretrained/")
    pub.add_argument("--to", default=None, help="default pretrained/ (files go to <to>/<profile>/<run>/)")
    pub.add_argument("--force", action="store_true", help="copy a run's files over a published copy of the same "
                     "policy too (by default such a run is skipped: its committed results may be newer)")


def _convert_policy_parser(sub, profiles: str) -> None:
    cv = sub.add_parser("convert-policy", help="convert a trusted SB3-style policy zip into a policy.safetensors",
                        description="Reading a zip unpickles what it holds, which can run code: convert only zips "
                        "you or vinepaper wrote. The converted policy is checked to act exactly as the zip's.")
    cv.add_argument("path", help="the policy.zip")
    cv.add_argument("--algo", required=True, help="the algorithm that wrote it (ppo, sac, td3, ...)")
    cv.add_argument("--out", default=None, help="default: policy.safetensors beside the zip")
    cv.add_argument("--trusted", action="store_true", help="say that you trust the file (required)")


def _controllers_parser(sub, profiles: str) -> None:
    ct = sub.add_parser("controllers", help="drive an agent-free controller (MPPI) over the validation legs and the "
                        "benchmark; writes its committed tables",
                        description="MPPI's candidate settings over every validation leg (where its settings are "
                        "chosen: most legs finished, then fewest collision steps), then the chosen settings over every "
                        "benchmark leg; writes pretrained/controllers/<name>-validation.csv.gz and "
                        "<name>-benchmark.csv.gz. Needs the aerial map.")
    from vinepaper.experiments.controllers import committed

    ct.add_argument("--name", default=committed()[0], help=f"the controller: one of {', '.join(committed())} (those "
                    f"whose tables are committed; default {committed()[0]})")
    ct.add_argument("--cores", type=int, default=1, help="processes driving at a time (default 1)")
    ct.add_argument("--skip-validation", action="store_true", help="keep the committed validation table")


def _site_parser(sub, profiles: str) -> None:
    st = _profile_parser(sub, "site", profiles, help="render executed notebooks and figures into a static site "
                         "(vinepaper results does it itself)", description="Every executed notebook as a page with "
                         "its figures, Table 1, the findings and the figures, each page stamped with profile, map "
                         "and seeds.")
    st.add_argument("--map", dest="map_source", default="aerial", help="the map the results used (for the stamp)")
    st.add_argument("--seeds", default=None, help='JSON {"algo": [seeds]} for the stamp (default: the executed '
                    "training notebooks' agents and seeds)")
    st.add_argument("--notebooks", default=None, help="executed notebooks (default build/<profile>/notebooks)")
    st.add_argument("--figures", default=None, help="default figures/ (quick) or build/<profile>/figures")
    st.add_argument("--out", default=None, help="default build/<profile>/site")
    st.add_argument("--runs", default=None, help="the profile's run directories, for the page of every run "
                    "(default runs/<profile>)")


def _drive_parsers(sub, profiles: str) -> None:
    """One subcommand per table a run's policy is driven for (:mod:`vinepaper.experiments.runtables`)."""
    for t in (runtables.BENCHMARK, *runtables.REGISTRY.values()):
        bm = _profile_parser(sub, t.step, profiles, runs_dir=True, help=t.help, description=t.description)
        bm.add_argument("--algo", required=True)
        bm.add_argument("--seed", type=int, required=True)
        bm.add_argument("--map", dest="map_source", choices=MAP_CHOICES, default="auto")


def _verify_parser(sub, profiles: str) -> None:
    vf = _profile_parser(sub, "verify", profiles,
                         help="re-derive committed results from committed weights and report differences",
                         description="Evaluate every committed run of a profile again (the test evaluation, bit for "
                         "bit, and a sample of its benchmark legs; every leg with --all) and report per file: "
                         "same, or the first differing field with both values. rc 0: no difference; 1: "
                         "differences; 2: missing or refused files.")
    vf.add_argument("--all", dest="all_legs", action="store_true", help="drive every benchmark leg, not a sample")
    vf.add_argument("--runs", default=None, help="comma-separated run names (e.g. sac-seed0,ppo-seed3); default all")
    vf.add_argument("--no-benchmark", action="store_true", help="check the test evaluations only")
    vf.add_argument("--threads", type=int, default=None, help="torch and numba threads (results do not depend on it)")
    vf.add_argument("--cores", type=int, default=1, help="runs checked at once, each in a process of its own with one "
                    "thread (default 1; the verdicts do not depend on it)")
    vf.add_argument("--root", default=None, help="where the committed runs are (default pretrained/)")
    vf.add_argument("--update", action="store_true", help="write the runs' evaluations and leg tables again with "
                    "this code (after an intended change of the evaluation), then verify them")
    vf.add_argument("--restamp", action="store_true", help="where every check is the same, record this commit and the "
                    "files' hashes as what re-derives the result (after a change that moves no number; the pipeline "
                    "then installs the committed results instead of computing them again); leg tables only with --all")
    vf.add_argument("--from-history", action="store_true", help="with --restamp: drive nothing; where a step now reads "
                    "a file a result did not record, record it if git shows it the same at the result's commit")


def _train_parser(sub, profiles: str) -> None:
    """``train``'s flags are :class:`~vinepaper.experiments.training.TrainArgs`' fields, with their help."""
    from vinepaper.experiments.training import TrainArgs, field_help
    from vinepaper.vocabulary import ALGOS  # in table order

    tr = sub.add_parser("train", help="train one agent for one seed under a profile (data/profiles.json)",
                        description="Train one agent for one seed; rerunning the same command resumes it exactly.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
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


#: The subparsers in the order ``vinepaper --help`` lists them; each adds its subcommand(s) to the parser.
PARSERS = (_results_parser, _publish_parser, _convert_policy_parser, _controllers_parser, _site_parser,
           _drive_parsers, _verify_parser, _train_parser)


def build_parser() -> argparse.ArgumentParser:
    """The ``vinepaper`` command line: one subparser per subcommand of :data:`vinepaper.experiments.cli.COMMANDS`
    (each added by its function of :data:`PARSERS`)."""
    from vinepaper import __version__
    from vinepaper.config import ConfigError
    from vinepaper.profiles import profile_names

    try:  # the parser is built for every command, --version included: a broken profiles file must not stop it
        profiles = f"one of {', '.join(profile_names())} (data/profiles.json)"
    except ConfigError as exc:
        profiles = f"a profile of data/profiles.json ({exc})"
    parser = argparse.ArgumentParser(prog="vinepaper", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"vinepaper {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in PARSERS:
        add(sub, profiles)
    return parser
