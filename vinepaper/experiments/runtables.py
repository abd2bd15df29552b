"""The tables a run's policy is driven into besides its test evaluation and its benchmark legs, one registration
each: what drives it, the CLI command that writes it, and how ``vinepaper verify`` re-derives a committed one.

A table registered here gets, with no other change: its subcommand (``vinepaper <step> --algo A --seed N``), its
re-derivation and comparison row by row in ``vinepaper verify``, its rewrite in ``--update`` and its re-stamp in
``--restamp``, and its place among a published run's files. Its step (the files it reads) is in
:data:`vinepaper.experiments.steps.STEPS` and its file name in :data:`~vinepaper.experiments.steps.TABLES`; the
pipeline's rule for it is in ``workflow/Snakefile``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import import_module

from vinepaper.experiments import steps


@dataclass(frozen=True)
class RunTable:
    """One per-run table: ``module.function(run, algo, *, world, write, log, **settings)`` drives it."""

    step: str  # its name in steps.STEPS and steps.TABLES, and its subcommand
    help: str  # the subcommand's one line
    description: str  # and its paragraph
    module: str  # the module (under vinepaper.experiments) that drives it
    function: str  # and its function
    key: str | tuple[str, ...] = ""  # the column(s) that name a row beside its scenario, in verify's messages
    what: str = "rows"  # the rows' plural, in verify's messages
    text_columns: tuple[str, ...] = ("scenario",)  # read as text (a scenario named "1" is not the number 1)
    #: the settings a committed table was driven with, read back from it (for verify and --update)
    settings_of: Callable = field(default=lambda table: {})
    #: the settings the subcommand drives with, from the run's profile (a ``Profile``)
    settings_for: Callable = field(default=lambda profile: {})
    #: why a committed ``table`` cannot be used on ``map_name`` ("" if it can): by default, driven on another map
    stale_reason: Callable = field(default=lambda table, map_name: "" if set(table.get("map", ())) == {map_name}
                                   else "from another map")

    @property
    def file(self) -> str:
        return steps.TABLES[self.step]

    def drive(self, run, algo: str, *, world=None, map_source: str = "auto", write: bool = True, log=print,
              **settings):
        fn = getattr(import_module(f"vinepaper.experiments.{self.module}"), self.function)
        return fn(run, algo, world=world, map_source=map_source, write=write, log=log, **settings)

    def compared_columns(self) -> list[str]:
        """The columns verify compares: ``algo``, ``seed`` and the driving module's ``COLUMNS``."""
        return ["algo", "seed", *import_module(f"vinepaper.experiments.{self.module}").COLUMNS]

    def command(self, algo: str, seed: int, profile: str) -> str:
        """The command that drives this table for one run."""
        from vinepaper.paths import RunId

        return f"vinepaper {self.step} {RunId(profile, algo, int(seed)).flags}"

    def fix(self, algo: str, seed: int, profile: str) -> str:
        return f"drive them again: {self.command(algo, seed, profile)}"


def _perturb_settings(table) -> dict:
    return {"k": int(table["k"].iloc[0]), "seed": int(table["perturb_seed"].iloc[0])}


def _crops_settings(table) -> dict:
    return {"n": int(table.groupby("scenario").size().max())}


def _fresh_settings(table) -> dict:
    return {"n": int(table["episode"].max()) + 1, "max_steps": int(table["max_steps"].iloc[0])}


def _k_sweep(table) -> dict:
    """The hybrid's spacings a leg table was driven with (its rows' ``k_m``)."""
    if "controller" not in table or "k_m" not in table:
        return {}
    ks = table.loc[table["controller"] == "hybrid", "k_m"]
    return {"k_sweep": tuple(sorted(float(k) for k in set(ks)))} if len(ks) else {}


def _k_sweep_for(profile) -> dict:
    from vinepaper.experiments.benchmark import K_SWEEP

    return {"k_sweep": profile.k_sweep or K_SWEEP}


def _validation_settings(table) -> dict:
    return {"n_synthetic": int(table.loc[table["kind"] == "synthetic", "scenario"].nunique()), **_k_sweep(table)}


def _fallback_settings(table) -> dict:
    val = table[table["table"] == "validation"]
    return {"n_synthetic": int(val.loc[val["kind"] == "synthetic", "scenario"].nunique()),
            "thresholds": tuple(sorted(float(t) for t in set(val["threshold"])))}


REGISTRY: dict[str, RunTable] = {t.step: t for t in (
    RunTable("perturb", "drive one run's policy over the test scenarios from perturbed starts",
             "The perturbed-rollout protocol: each test scenario driven 32 times by the test protocol from the nominal "
             "start perturbed by up to 0.5 degrees of heading and 1 cm of position; writes <run>/perturbed.csv.gz.",
             "perturbed", "perturb_run", key="rollout", what="perturbed rollouts", settings_of=_perturb_settings,
             settings_for=lambda profile: {"k": profile.perturbed_rollouts}),
    RunTable("crops", "drive one run's policy over the alternative test crops",
             "Each test scenario's 20 alternative crops (the same size and waypoints elsewhere in the aerial map's "
             "held-out region) driven by the test protocol; writes <run>/crops.csv.gz.",
             "crops", "crops_run", key="crop", what="alternative crops", text_columns=("scenario", "crop"),
             settings_of=_crops_settings),
    RunTable("validate", "drive one run's policy over the validation scenarios",
             "Every leg of the validation scenarios (apart from the benchmark and the test crops) driven raw and by "
             "the hybrid at each k of 1-5 m, by the benchmark's leg protocol: where each agent's k is chosen; "
             "writes <run>/validation.csv.gz.",
             "validation", "validation_run", key=("controller", "k_m", "leg"), what="validation legs",
             settings_of=_validation_settings,
             settings_for=lambda profile: {"n_synthetic": profile.validation_vineyards, **_k_sweep_for(profile)}),
    RunTable("fresh", "drive one run's published policy over fresh training-route episodes",
             "The published policy on its training routes (both directions) from 8 start headings per route drawn "
             "apart from the periodic evaluation's, which chose it: its success on episodes that played no part in "
             "the choice; writes <run>/fresh.csv.gz.",
             "fresh", "fresh_run", key=("route", "direction", "episode"), what="fresh episodes",
             text_columns=("segment",),
             settings_of=_fresh_settings, settings_for=lambda profile: {"max_steps": profile.max_steps}),
    RunTable("fallback", "drive a path agent with the tracker taking over near rough ground",
             "The fallback switch (a path-conditioned agent whose robot the pure-pursuit tracker drives wherever the "
             "look-ahead impassability reaches a threshold): each candidate threshold over the validation legs, the "
             "one that finishes the most over the benchmark; writes <run>/fallback.csv.gz.",
             "fallback", "fallback_run", key=("table", "threshold", "leg"), what="fallback legs",
             settings_of=_fallback_settings, settings_for=lambda profile: {"n_synthetic": profile.validation_vineyards},
             stale_reason=lambda table, map_name: _benchmark_stale(table, map_name)),
)}


def _benchmark_stale(table, map_name: str) -> str:
    from vinepaper.experiments.benchmark import bench_id

    if set(table.get("map", ())) != {map_name}:
        return "from another map"
    ids = {bench_id(**_k_sweep(table))} if "controller" in table else {bench_id()}
    return "" if set(table.get("bench_id", ())) == ids else "from another benchmark or protocol"


#: The scenario benchmark's leg table: a run table too (collected the same way), though its subcommand, its
#: verification (a sample of legs) and its place in a published run are its own.
BENCHMARK = RunTable("benchmark", "drive one run's policy over the scenario benchmark",
                     "Every leg of the scenario benchmark and of the two test scenarios, driven raw and by the hybrid "
                     "W-A* + agent controller (k = 1-5 m); writes <run>/benchmark.csv.gz.",
                     "benchmarkrun", "benchmark_run", key=("controller", "k_m", "leg"), what="legs",
                     settings_of=_k_sweep, settings_for=_k_sweep_for, stale_reason=_benchmark_stale)


def get(step: str) -> RunTable:
    """The registered table ``step``, or the benchmark's (:data:`BENCHMARK`) for ``"benchmark"``."""
    if step == BENCHMARK.step:
        return BENCHMARK
    try:
        return REGISTRY[step]
    except KeyError:
        raise ValueError(f"unknown run table {step!r}: one of {', '.join((BENCHMARK.step, *REGISTRY))}") from None


def published_files() -> tuple[str, ...]:
    """The registered tables' file names (published with a run where it has them)."""
    return tuple(t.file for t in REGISTRY.values())


def run_policy(run, algo: str, device: str = "cpu"):
    """The run's policy file and the policy loaded from it (to drive a table with).

    :raises FileNotFoundError: the run has no policy file yet (naming the command that makes one)."""
    from pathlib import Path

    from vinepaper import paths
    from vinepaper.agents import load_policy

    policy_file = Path(run) / paths.POLICY_FILE
    if not policy_file.exists():
        raise FileNotFoundError(f"{run} has no {paths.POLICY_FILE}: train it first (vinepaper train ...)")
    return policy_file, load_policy(algo, policy_file, device=device)


def finish(table, run, algo: str, step: str, world, *, write: bool = True):
    """``table`` as a run table of ``step``: the run's identity first (``algo``, ``seed``, ``profile``, ``map``),
    its provenance last (commit, map and policy sha256, versions, the step's input hashes:
    :func:`vinepaper.provenance.stamp`), written atomically to ``<run>/<the step's file>`` unless ``write`` is
    False. Returns the table."""
    import json
    from pathlib import Path

    from vinepaper import paths, provenance
    from vinepaper.io import atomic_write

    run = Path(run)
    policy_file, rid = run / paths.POLICY_FILE, paths.RunId.of(run)
    st = provenance.stamp(profile=rid.profile, map_name=world.map_name, map_sha256=world.map_sha256,
                          policy=policy_file, inputs=steps.input_hashes(step, policy_file))
    for i, (key, value) in enumerate((("algo", algo), ("seed", rid.seed), ("profile", rid.profile),
                                      ("map", world.map_name))):
        table.insert(i, key, value)
    for key, value in (("commit", st["commit"]), ("dirty", st["dirty"]), ("map_sha256", st["map_sha256"]),
                       ("policy_sha256", st["policy_sha256"]), ("versions", json.dumps(st["versions"], sort_keys=True)),
                       ("inputs", json.dumps(st["inputs"], sort_keys=True))):
        table[key] = value
    if write:
        atomic_write(run / steps.TABLES[step], lambda tmp: table.to_csv(tmp, index=False, compression={
            "method": "gzip", "mtime": 0}))
    return table


def collect(step: str, root, seed_map: dict, *, profile: str, map_source: str = "auto", compute_missing: bool = True,
            skip_missing: bool = False, log=print):
    """The registered table ``step`` of every run ``<root>/<algo>-seed<N>/`` of ``seed_map``, concatenated (an
    agent ``"<algo>@<profile>"`` is that profile's committed runs, its rows' ``algo`` the agent's name).

    A run's table is used when it was driven on this map (its ``map`` column; the benchmark's also against this
    benchmark and leg protocol, its ``bench_id``); otherwise, with
    ``compute_missing``, the run is driven now with ``profile``'s settings (as its subcommand drives it): written
    beside a run of ``runs/``, kept in memory for the committed ``pretrained/`` (a notebook never changes committed
    files). Whether it is current with the code is the pipeline's business (``vinepaper.experiments.steps``), as
    for every table.

    :param skip_missing: with ``compute_missing`` False, leave out a run without a table (saying so; none at all
        gives an empty table) instead of raising.
    :raises FileNotFoundError: a table is missing and neither ``compute_missing`` nor ``skip_missing`` is set (naming
        the command that drives it), or ``seed_map`` names no run.
    """
    from pathlib import Path

    import pandas as pd

    from vinepaper import paths
    from vinepaper.analysis.runs import run_path, split_agent
    from vinepaper.profiles import load_profile
    from vinepaper.sim.aerial import resolve_map
    from vinepaper.sim.world import World

    spec = get(step)
    root = Path(root)
    want_map = resolve_map(map_source, log=lambda _: None)
    world, parts = None, []
    for agent, seeds in seed_map.items():
        algo, other = split_agent(agent)  # "ppo@paper": the committed runs of another profile, with its settings
        for s in seeds:
            run = run_path(root, agent, s)
            base = run.parent.resolve()
            committed = base == paths.PRETRAINED.resolve() or paths.PRETRAINED.resolve() in base.parents
            f = run / spec.file
            t = pd.read_csv(f, dtype={c: str for c in spec.text_columns}) if f.exists() else None
            why = "missing" if t is None else spec.stale_reason(t, want_map)
            if why and not compute_missing:
                if skip_missing:
                    log(f"{agent} seed {s} of {other or profile}: no {spec.file} ({why}), left out")
                    continue
                raise FileNotFoundError(f"{f} is {why}: run `{spec.command(algo, s, other or profile)}`")
            if why:
                log(f"{run.name}: {spec.file} {why}; driving it now" + (" (kept in memory)" if committed else ""))
                world = world or World(map_source)
                settings = spec.settings_for(load_profile(other or profile))
                t = spec.drive(run, algo, world=world, write=not committed, log=log, **settings)
            parts.append(t.assign(profile=other or profile, seed=int(s), algo=agent))
    if not parts and not skip_missing:
        raise FileNotFoundError(f"no runs to collect under {root}")
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


@dataclass(frozen=True)
class Sources:
    """The runs a benchmark notebook shows (:func:`sources`): ``runs`` ``{profile: (root, {agent: [seeds]})}`` (the
    notebook's profile first), the seeds set apart from every table (``{agent: [seeds]}``), what was found (a
    paragraph) and the line stamped on every figure and table."""

    runs: dict
    apart: dict
    found: str
    note: str

    @property
    def seed_map(self) -> dict:
        """The notebook's own profile's ``{agent: [seeds]}``."""
        return next(iter(self.runs.values()))[1]


def sources(profile: str, runs_dir=None, algos=None, seeds=None, *, apart=None, compare=None, map_source="auto",
            world_note: str = "", tables=("benchmark", "validate"), log=print) -> Sources:
    """Notebooks 07 and 08's runs: ``profile``'s (:func:`vinepaper.analysis.runs.discover`, its agents of
    ``algos``, less the seeds set ``apart``) and each profile of ``compare`` beside them (every agent it has).
    ``compare`` None: the profiles trained on the general pool
    (:data:`vinepaper.analysis.generalisation.POOL_PROFILES`), each shown only where its ``tables`` were driven on
    this map (driving them is a choice, made by naming it)."""
    from vinepaper.analysis import results
    from vinepaper.analysis.generalisation import agent_name

    root, seed_map, found = results.discover(profile, runs_dir, algos, seeds)
    seed_map, apart_seeds, apart_note = results.set_apart(seed_map, apart)
    found += f"; {apart_note}" if apart_note else ""
    runs = {profile: (root, seed_map)}
    from vinepaper.analysis.generalisation import POOL_PROFILES

    others = [p for p in POOL_PROFILES if p != profile] if compare is None else list(compare)
    for other in others:
        try:
            o_root, o_seeds, o_found = results.discover(other, None, None, None)  # every agent it has
        except FileNotFoundError as exc:
            log(f"{other}: {exc}")
            continue
        o_seeds = {a: s for a, s in o_seeds.items() if s}
        if not o_seeds:
            continue
        if compare is None:
            try:
                for step in tables:
                    collect(step, o_root, o_seeds, profile=other, map_source=map_source, compute_missing=False)
            except FileNotFoundError as exc:
                log(f"{other}: not shown ({exc}); compare=[{other!r}] drives its runs on this map")
                continue
        runs[other] = (o_root, o_seeds)
        found += f"\n{o_found}"
    note = results.provenance(profile, seed_map, world_note)
    for other, (_, o_seeds) in list(runs.items())[1:]:
        note += f"; profile {other}: " + ", ".join(f"{agent_name(a, other)} {s}" for a, s in o_seeds.items())
    return Sources(runs, apart_seeds, found, note + "; the scenario benchmark (data/benchmark.json)")


def agents_legs(agents, *, runs_dir=None, map_source: str = "auto", log=print):
    """The benchmark legs of each ``(profile, algo)`` of ``agents`` (the ablation questions' agents,
    :func:`vinepaper.analysis.ablations.agents`): every evaluated seed in ``runs_dir`` (or ``runs/``), else the
    committed ``pretrained/<profile>/`` — where their leg tables were driven on this map, never driving them (an
    agent without them is left out, saying so). Rows carry ``profile`` and ``algo``."""
    from pathlib import Path

    import pandas as pd

    from vinepaper import paths
    from vinepaper.analysis.runs import evaluated

    parts = []
    for profile, algo in agents:
        bases = [paths.RUNS if runs_dir is None else Path(runs_dir), paths.PRETRAINED]
        root = next((b / profile for b in bases if evaluated(b / profile, algo)), None)
        if root is None:
            continue
        try:
            t = collect("benchmark", root, {algo: evaluated(root, algo)}, profile=profile, map_source=map_source,
                        compute_missing=False)
        except FileNotFoundError as exc:
            log(f"{algo} of {profile}: left out of the open questions ({exc})")
            continue
        parts.append(t.assign(profile=profile, algo=algo))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["profile", "algo", "seed", "controller", "kind", "scenario", "finished"])


def shown_beside(profile: str, agents=(), root=None) -> list:
    """The committed files of other profiles that notebooks 07 and 08 show beside ``profile``'s runs, so that the
    pipeline reruns them when one changes: the agent-free controllers' tables, the leg, validation and fallback tables
    of the pool profiles (:data:`~vinepaper.vocabulary.POOL_PROFILES`), and the leg tables and evaluations of the
    ablation questions' ``agents`` (``(profile, algo)``, :func:`vinepaper.analysis.ablations.agents`). ``root``:
    where the committed runs are (default ``pretrained/``)."""
    from pathlib import Path

    from vinepaper import paths
    from vinepaper.vocabulary import POOL_PROFILES

    root = paths.PRETRAINED if root is None else Path(root)
    wanted = [(other, "*", (steps.TABLES["benchmark"], steps.TABLES["validate"], steps.TABLES["fallback"]))
              for other in POOL_PROFILES]
    wanted += [(other, algo, (steps.TABLES["benchmark"], "evaluation.json")) for other, algo in agents]
    files = {f for other, algo, names in wanted if other != profile for name in names
             for f in (root / other).glob(f"{paths.RunId.glob(algo)}/{name}")}
    return sorted((root / "controllers").glob("*.csv.gz")) + sorted(files)
