"""``vinepaper verify``: re-derive committed results from committed weights with the code in front of you.

For each committed run ``pretrained/<profile>/<algo>-seed<N>/``:

* **the test evaluation** (``evaluation.json`` and its traces): the run's policy is evaluated again by notebook 05's
  protocol (:func:`vinepaper.experiments.evaluation.evaluate_run`, nothing written) and every row, every field and
  every trace array is compared **bit for bit**;
* **the scenario benchmark's legs** (``benchmark.csv.gz``): a sample of legs (every leg with ``all_legs``) is
  driven again (:func:`vinepaper.experiments.benchmark.run_legs`) and every column is compared bit for bit except
  the measured times (:data:`vinepaper.experiments.benchmark.MEASURED_COLUMNS`, milliseconds that no two runs
  repeat). A sampled leg that differs is judged in the batch the table was driven in, every leg of its controller
  (a recurrent policy's unrounded state can carry a smaller batch's last-bit difference until a torque rounds the
  other way);
* **the provenance**: the policy file's sha256 must be the one the evaluation and the leg table recorded.

Bit for bit holds because evaluation is exact by construction (float64 inference, torques rounded to
:data:`vinepaper.sim.mdp.TORQUE_QUANTUM`; :mod:`vinepaper.agents.exact`), whatever the CPU or threads, for the
batch a result was driven in.

Each file gets one :class:`Check`: ``same``, ``differs`` (with the first differing field and both values),
``missing`` or ``refused`` (unreadable, or the policy is not the one evaluated), each with the fix.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.experiments.compare import STATUSES, Check, csv_roundtrip, first_difference, normal  # noqa: F401

#: Scenarios per kind whose legs ``verify`` drives by default (``all_legs`` drives every one).
SAMPLE_SCENARIOS = 1
#: Controllers a default sample drives (the hybrid at one spacing); ``all_legs`` drives every one in the table.
SAMPLE_CONTROLLERS = (("raw", None), ("hybrid", 2.0))


# ------------------------------------------------------------------------------------------ evaluation
def verify_evaluation(run: Path, algo: str, world) -> list[Check]:
    """Re-derive ``run/evaluation.json`` and its traces (see the module docstring)."""
    from vinepaper import provenance
    from vinepaper.experiments.evaluation import EVALUATION_FILE, evaluate_run
    from vinepaper.sim.trace import load_trace, segment_path, trace_path

    path = run / EVALUATION_FILE
    rel = provenance.repo_path(path)
    fix = f"re-evaluate: vinepaper results --profile {run.parent.name} (or notebook 05 for {run.name})"
    if not path.exists():
        return [Check(rel, "missing", fix)]
    try:
        committed = json.loads(path.read_text())
        rows, segments = committed["rows"], committed.get("segments", [])
    except (OSError, ValueError, KeyError, TypeError) as e:
        return [Check(rel, "refused", f"not an evaluation file ({type(e).__name__}: {e}); {fix}")]
    policy = run / paths.POLICY_FILE
    recorded = (committed.get("provenance") or {}).get("policy_sha256")
    if recorded is not None and recorded != provenance.sha256_file(policy):
        return [Check(rel, "refused", f"{paths.POLICY_FILE} has sha256 {provenance.sha256_file(policy)[:12]}…, "
                      f"not the {recorded[:12]}… this evaluation records: the policy changed after it was "
                      f"evaluated; {fix}")]
    proto = committed.get("protocol") or {}
    result, _ = evaluate_run(run, algo, n_per_leg=int(proto.get("n_per_leg", 1)),
                             rollout_seed=int(proto.get("rollout_seed", 0)), profile=committed.get("profile"),
                             seed=committed.get("seed"), write=False, world=world)
    new_rows = normal([ev.row() for ev in result["evaluations"]])
    out = []
    d = first_difference(rows, new_rows, "rows")
    if d is None:
        from vinepaper.sim import metrics

        seg_rows = normal([{"scenario": name, "leg": k, "success": tr.success, "n_steps": len(tr),
                             "path_length_m": metrics.path_length(tr.points)}
                            for name, traces in result["segments"].items() for k, tr in enumerate(traces)])
        d = first_difference(segments, seg_rows, "segments")
    if d is None and committed.get("provenance") is None:
        d_note = "no provenance recorded (re-evaluate to stamp it)"
    else:
        d_note = ""
    out.append(Check(rel, "same" if d is None else "differs", d or d_note))
    traces = [(trace_path(run, ev.scenario), ev.trace) for ev in result["evaluations"]]
    traces += [(segment_path(run, name, k), tr) for name, trs in result["segments"].items()
               for k, tr in enumerate(trs)]
    bad = []
    for f, tr in traces:
        if not f.exists():
            out.append(Check(provenance.repo_path(f), "missing", fix))
            continue
        try:
            old = load_trace(f)
        except Exception as e:  # noqa: BLE001 - any unreadable trace is named, not raised
            out.append(Check(provenance.repo_path(f), "refused", f"unreadable ({type(e).__name__}); {fix}"))
            continue
        diff = _trace_difference(old, tr)
        if diff:
            bad.append(Check(provenance.repo_path(f), "differs", diff))
    out += bad
    if not bad and all(c.status == "same" for c in out[1:]):
        out.append(Check(provenance.repo_path(run) + "/{trace,segment}-*.npz", "same", f"{len(traces)} traces"))
    return out


def _trace_difference(old, new) -> str | None:
    from vinepaper.sim.trace import _ARRAYS

    for k in _ARRAYS:
        a, b = np.asarray(getattr(old, k)), np.asarray(getattr(new, k))
        if a.shape != b.shape:
            return f"{k}: committed shape {a.shape}, now {b.shape}"
        if not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
            i = int(np.flatnonzero((a != b).ravel())[0])
            at = ", ".join(str(int(j)) for j in np.unravel_index(i, a.shape))
            return f"{k}[{at}]: committed {a.ravel()[i].item()!r}, now {b.ravel()[i].item()!r}"
    for k in ("end_reason", "first_failure"):
        if tuple(np.atleast_1d(getattr(old, k))) != tuple(np.atleast_1d(getattr(new, k))):
            return f"{k}: committed {getattr(old, k)!r}, now {getattr(new, k)!r}"
    return None


# ------------------------------------------------------------------------------------------- benchmark
def sample_scenarios(scenarios, n_per_kind: int = SAMPLE_SCENARIOS) -> list:
    """The first ``n_per_kind`` scenarios of each kind (aerial, synthetic, test): a fixed, stated sample."""
    seen: dict[str, int] = {}
    out = []
    for sc in scenarios:
        kind = getattr(sc, "kind", "paper")
        if seen.get(kind, 0) < n_per_kind:
            out.append(sc)
            seen[kind] = seen.get(kind, 0) + 1
    return out


def verify_benchmark(run: Path, algo: str, world, *, all_legs: bool = False,
                     n_per_kind: int = SAMPLE_SCENARIOS) -> list[Check]:
    """Drive a sample of ``run/benchmark.csv.gz``'s legs again (every leg with ``all_legs``) and compare."""
    import pandas as pd

    from vinepaper import provenance
    from vinepaper.agents import load_policy
    from vinepaper.analysis.generalisation import LEG_COLUMNS
    from vinepaper.experiments import benchmark as eb

    path = run / eb.RESULT_FILE
    rel = provenance.repo_path(path)
    fix = f"drive it again: vinepaper benchmark {paths.RunId.of(run).flags}"
    if not path.exists():
        return [Check(rel, "missing", fix)]
    try:
        table = pd.read_csv(path)
        table["controller"], table["k_m"], table["scenario"], table["leg"]  # noqa: B018 - the columns must exist
    except Exception as e:  # noqa: BLE001 - an unreadable table is named, not raised
        return [Check(rel, "refused", f"not a leg table ({type(e).__name__}: {e}); {fix}")]
    from vinepaper.experiments.runtables import _k_sweep

    now = eb.bench_id(**_k_sweep(table))
    if "bench_id" in table and set(table["bench_id"]) != {now}:
        return [Check(rel, "differs", f"driven against another benchmark or protocol (bench_id "
                      f"{sorted(set(table['bench_id']))} , now {now}); {fix}")]
    policy_file = run / paths.POLICY_FILE
    if "policy_sha256" in table:
        want = provenance.sha256_file(policy_file)
        if set(table["policy_sha256"]) != {want}:
            return [Check(rel, "refused", f"{paths.POLICY_FILE} has sha256 {want[:12]}…, not the one the table "
                          f"records: the policy changed after it was driven; {fix}")]
    scenarios = eb.scenarios_for(world)
    chosen = scenarios if all_legs else sample_scenarios(scenarios, n_per_kind)
    names = {sc.name for sc in chosen}
    policy = load_policy(algo, policy_file)
    if all_legs:
        combos = sorted({(c, None if pd.isna(k) else float(k)) for c, k in zip(table["controller"], table["k_m"],
                                                                               strict=True)},
                        key=lambda ck: (ck[0], ck[1] or 0.0))
    else:
        combos = [ck for ck in SAMPLE_CONTROLLERS
                  if ((table["controller"] == ck[0]) & (table["k_m"].isna() if ck[1] is None
                                                        else table["k_m"] == ck[1])).any()]
    compare = [c for c in LEG_COLUMNS if c not in eb.MEASURED_COLUMNS]

    def difference(controller, k, scs) -> tuple[int, str | None, str | None]:
        """(legs driven, the first difference or None, the differing leg where a field differs)"""
        runs = eb.run_legs(policy, scs, controller, k_m=k or 2.0)
        new = csv_roundtrip(pd.DataFrame(eb.leg_rows(runs, scs)))[compare]
        sel = table["controller"] == controller
        sel &= table["k_m"].isna() if k is None else table["k_m"] == k
        old = table[sel & table["scenario"].isin({sc.name for sc in scs})][compare].reset_index(drop=True)
        label = controller + (f" k={k:g}" if k is not None else "")
        if len(old) != len(new):
            return len(new), f"{label}: the table holds {len(old)} legs of them, driving gives {len(new)}", None
        for i in range(len(new)):
            if d := first_difference(normal(old.iloc[i].to_dict()), normal(new.iloc[i].to_dict()), ""):
                leg = f"{label}, {new.iloc[i]['scenario']} leg {new.iloc[i]['leg']}"
                return len(new), f"{leg}: {d}", leg
        return len(new), None, None

    n_legs, notes = 0, []
    batch = [sc for sc in scenarios if sc.name in set(table["scenario"])]  # the scenarios the table was driven with
    for controller, k in combos:
        n, d, leg = difference(controller, k, chosen)
        if leg and not all_legs and len(batch) > len(chosen):
            # a recurrent state is not rounded: a smaller batch's last-bit difference can grow until a torque rounds
            # the other way (docs/model.md#exact-evaluation); the table's batch of all its legs judges the sample
            n, d, _ = difference(controller, k, batch)
            if d is None:
                notes.append(f"the sample's {leg} differed when driven in the sample's batch and is the same in the "
                             f"table's batch of every leg ({n} legs)")
        n_legs += n
        if d:
            return [Check(rel, "differs", f"{d}; {fix}")]
    missing_prov = "" if "commit" in table else "; no provenance recorded (drive it again to stamp it)"
    scope = "every leg" if all_legs else f"{len(chosen)} scenarios ({', '.join(sorted(names))})"
    return [Check(rel, "same", f"{n_legs} legs re-driven, {scope}" + "".join(f"; {m}" for m in notes)
                  + f"; times (plan_ms, inference_ms) are measurements, not compared{missing_prov}")]


def verify_table(run: Path, algo: str, world, step: str) -> list[Check]:
    """Drive the run's registered table ``step`` (:mod:`vinepaper.experiments.runtables`: perturbed rollouts,
    alternative crops, validation legs) again with the settings it records, and compare every row; none where the
    run has no such table."""
    import pandas as pd

    from vinepaper import provenance
    from vinepaper.experiments import runtables

    spec = runtables.get(step)
    path = run / spec.file
    if not path.exists():
        return []
    rel = provenance.repo_path(path)
    rid = paths.RunId.of(run)
    fix = spec.fix(algo, rid.seed, rid.profile)
    try:
        table = pd.read_csv(path, dtype={c: str for c in spec.text_columns})
        settings = spec.settings_of(table)
        table[spec.compared_columns()]  # noqa: B018 - the columns must exist
    except Exception as e:  # noqa: BLE001 - an unreadable table is named, not raised
        return [Check(rel, "refused", f"not a table of {spec.what} ({step}; {type(e).__name__}: {e}); {fix}")]
    if (bad := _policy_changed(run, table, rel, fix)) is not None:
        return [bad]
    from vinepaper.sim.aerial import AerialMapUnavailable

    try:
        world = _world_of(table, world)
    except (ValueError, AerialMapUnavailable) as e:  # named per table: the other tables and runs are still checked
        return [Check(rel, "refused", f"{str(e).splitlines()[0]}; {fix}")]
    new = csv_roundtrip(spec.drive(run, algo, world=world, write=False, log=lambda *_: None, **settings))
    for col in spec.text_columns:
        new[col] = new[col].astype(str)
    shown = ", ".join(f"{k} = {v}" for k, v in settings.items())
    return [_compare_rows(rel, table, new, spec.compared_columns(), spec.key, spec.what, fix, spec.text_columns[0])
            or Check(rel, "same", f"{len(new)} {spec.what} re-driven" + (f" ({shown})" if shown else ""))]


def _world_of(table, world):
    """The world ``table`` was driven on: ``world``, or the one of the map its ``map`` column names where that is
    another (a run's tables need not share its evaluation's map: some were driven once the aerial map was at hand).

    :raises ValueError: the column names more than one map, or one that is neither aerial nor synthetic."""
    maps = set(table["map"].dropna().astype(str)) if "map" in table else set()
    if not maps or maps == {world.map_name}:
        return world
    if len(maps) > 1 or not maps <= {"aerial", "synthetic"}:
        raise ValueError(f"its map column names {', '.join(sorted(maps))}: one table is driven on one map, "
                         "aerial or synthetic")
    return _world_named(maps.pop())


def _policy_changed(run: Path, table, rel: str, fix: str) -> Check | None:
    """A ``refused`` check when the run's policy file is not the one ``table`` records it drove, else None."""
    from vinepaper import provenance

    want = provenance.sha256_file(run / paths.POLICY_FILE)
    if "policy_sha256" in table and set(table["policy_sha256"]) != {want}:
        return Check(rel, "refused", f"{paths.POLICY_FILE} has sha256 {want[:12]}…, not the one the table records: "
                     f"the policy changed after it was driven; {fix}")
    return None


def _compare_rows(rel: str, table, new, cols, key, what: str, fix: str, where: str = "scenario") -> Check | None:
    """A ``differs`` check naming the first row (by its ``where`` column and the ``key`` column, or columns)
    where ``table`` and the re-driven ``new`` differ in ``cols``, else None."""
    old, new = table[cols].reset_index(drop=True), new[cols].reset_index(drop=True)
    if len(old) != len(new):
        return Check(rel, "differs", f"the table holds {len(old)} {what}, driving gives {len(new)}; {fix}")
    for i in range(len(new)):
        d = first_difference(normal(old.iloc[i].to_dict()), normal(new.iloc[i].to_dict()), "")
        if d:
            row = new.iloc[i]
            named = " ".join(f"{k} {row[k]}" for k in ((key,) if isinstance(key, str) else key))
            return Check(rel, "differs", f"{where} {row[where]} {named}: {d}")
    return None


# ------------------------------------------------------------------------------------------- one profile
def committed_runs(profile: str, root: Path | None = None, only: list[str] | None = None) -> list[Path]:
    """The run directories of ``profile`` under ``root`` (default ``pretrained/``), or those named in ``only``
    (``sac-seed0`` ...)."""
    base = Path(root or paths.PRETRAINED) / profile
    if not base.is_dir():
        top = Path(root or paths.PRETRAINED)
        have = sorted(p.name for p in top.iterdir() if p.is_dir()) if top.is_dir() else []
        raise FileNotFoundError(f"no committed runs for profile {profile!r} under {base.parent} (profiles there: "
                                f"{', '.join(have) or 'none'})")
    runs = sorted(p for p in base.iterdir() if p.is_dir() and (p / paths.POLICY_FILE).exists())
    if only:
        by = {p.name: p for p in runs}
        unknown = [n for n in only if n not in by]
        if unknown:
            raise FileNotFoundError(f"no committed run {unknown[0]!r} under {base} (runs: {', '.join(by)})")
        runs = [by[n] for n in only]
    return runs


def needs_aerial(runs: list[Path]) -> bool:
    """Whether the committed evaluations were made on the aerial map (what ``verify`` must use to re-derive them):
    their provenance says so, or (older files) their map note does not say synthetic."""
    for run in runs:
        try:
            info = json.loads((run / "evaluation.json").read_text())
        except (OSError, ValueError):
            continue
        prov = info.get("provenance") or {}
        if prov.get("map") == "aerial" or (not prov and "SYNTHETIC" not in str(info.get("map", ""))):
            return True
    return False


def _run_checks(run: Path, world, *, legs: bool, all_legs: bool, benchmark: bool) -> list[Check]:
    """Every check of one committed run (its evaluation; its leg table where ``legs``; its other tables where
    ``benchmark``)."""
    from vinepaper.experiments import runtables

    algo = paths.RunId.of(run).algo
    return (verify_evaluation(run, algo, world)
            + (verify_benchmark(run, algo, world, all_legs=all_legs) if legs else [])
            + ([c for step in runtables.REGISTRY for c in verify_table(run, algo, world, step)] if benchmark else []))


#: This process's :class:`~vinepaper.sim.world.World` per map (built once, for every run and table it checks).
_WORKER_WORLDS: dict = {}


def _world_named(map_name: str):
    """The :class:`~vinepaper.sim.world.World` of ``map_name`` (``"aerial"`` or ``"synthetic"``), built once."""
    from vinepaper.sim.world import World

    if map_name not in _WORKER_WORLDS:
        _WORKER_WORLDS[map_name] = World(map_name)
    return _WORKER_WORLDS[map_name]


def _worker_checks(run: str, map_name: str, legs: bool, all_legs: bool, benchmark: bool) -> list[Check]:
    """:func:`_run_checks` in a worker process of :func:`verify_profile` (one thread: the cores are the workers)."""
    from vinepaper.experiments.training import set_threads

    set_threads(1)
    return _run_checks(Path(run), _world_named(map_name), legs=legs, all_legs=all_legs, benchmark=benchmark)


def verify_profile(profile: str, *, root: Path | None = None, only: list[str] | None = None,
                   all_legs: bool = False, benchmark: bool = True, cores: int = 1, log=print) -> list[Check]:
    """Every check of every committed run of ``profile``; each verdict is logged as it comes, run by run in the
    runs' order. ``cores`` > 1 checks that many runs at once, each in a process of its own with one thread (the
    verdicts do not depend on it: evaluation is exact whatever the threads)."""
    from vinepaper.experiments.benchmark import RESULT_FILE
    from vinepaper.sim.world import World

    runs = committed_runs(profile, root, only)
    map_name = "aerial" if needs_aerial(runs) else "synthetic"
    world = None
    # a profile whose runs were never driven over the benchmark (the ablation probes) has no leg tables to check;
    # where some run has one, every run must
    legs = benchmark and any((run / RESULT_FILE).exists() for run in runs)
    checks: list[Check] = []
    with contextlib.ExitStack() as stack:
        if cores > 1 and len(runs) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            pool = stack.enter_context(ProcessPoolExecutor(min(cores, len(runs)),
                                                           mp_context=multiprocessing.get_context("spawn")))
            futures = [pool.submit(_worker_checks, str(run), map_name, legs, all_legs, benchmark) for run in runs]
            per_run = (f.result() for f in futures)  # in the runs' order, each as soon as it and those before are done
        else:
            world = World(map_name)
            per_run = (_run_checks(run, world, legs=legs, all_legs=all_legs, benchmark=benchmark) for run in runs)
        for run_checks in per_run:  # (--no-benchmark: the test evaluations only; the other tables where a run has them)
            for c in run_checks:
                log(c.line())
                checks.append(c)
    from vinepaper.experiments.controllercheck import CONTROLLERS_WITH, verify_controllers

    if profile == CONTROLLERS_WITH and root is None and only is None and benchmark and map_name == "aerial":
        for c in verify_controllers(world or World(map_name), all_legs=all_legs):
            log(c.line())
            checks.append(c)
    return checks
