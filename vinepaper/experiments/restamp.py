"""Writing committed results again, or recording that they re-derived: :func:`rederive_profile` rewrites every
committed run's tables with the code in front of you (for an intended change of the evaluation code), and
:func:`restamp_profile` records, after ``vinepaper verify`` found every file the same, the commit and input hashes
that re-derived them; no number changes."""

from __future__ import annotations

import io
import json
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments.verify import Check, committed_runs, needs_aerial
from vinepaper.io import jsonable


def rederive_profile(profile: str, *, root: Path | None = None, only: list[str] | None = None, log=print) -> list[Path]:
    """Write every committed run's test evaluation (and its leg table, where it has one) again with the code in
    front of you: for an intended change of the evaluation code, after which ``verify`` reports no difference.
    Returns the files written."""
    import pandas as pd

    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import runtables
    from vinepaper.experiments.evaluation import EVALUATION_FILE, evaluate_run
    from vinepaper.sim.world import World

    runs = committed_runs(profile, root, only)
    world = World("aerial" if needs_aerial(runs) else "synthetic")
    written = []
    for run in runs:
        rid = paths.RunId.of(run)
        algo = rid.algo
        old = {}
        try:
            old = json.loads((run / EVALUATION_FILE).read_text())
        except (OSError, ValueError):
            pass
        proto = old.get("protocol") or {}
        evaluate_run(run, algo, n_per_leg=int(proto.get("n_per_leg", 1)),
                     rollout_seed=int(proto.get("rollout_seed", 0)),
                     profile=profile, seed=rid.seed, world=world)
        written.append(run / EVALUATION_FILE)
        log(f"{run}: {EVALUATION_FILE} and its traces written")
        if (run / eb.RESULT_FILE).exists():
            eb.benchmark_run(run, algo, world=world, log=log)
            written.append(run / eb.RESULT_FILE)
        for spec in runtables.REGISTRY.values():  # the run's other tables, with the settings they were made with
            if (run / spec.file).exists():
                settings = spec.settings_of(pd.read_csv(run / spec.file, dtype={c: str for c in spec.text_columns}))
                spec.drive(run, algo, world=world, log=log, **settings)
                written.append(run / spec.file)
    return written


def restamp_evaluation(run: Path) -> Path:
    """Record, in ``run/evaluation.json``, the code that was just shown to re-derive it bit for bit: the provenance's
    ``commit`` and ``dirty`` become this checkout's and ``inputs`` the sha256 of the files its step reads now
    (:func:`vinepaper.experiments.steps.input_hashes`); every number stays as it is. Call it only after
    :func:`verify_evaluation` found every file ``same``."""
    from vinepaper import provenance
    from vinepaper.experiments import steps
    from vinepaper.io import write_text

    path = run / "evaluation.json"
    data = json.loads(path.read_text())
    commit, dirty = provenance.git_state()
    prov = data.get("provenance") or {}
    prov.update(commit=commit, dirty=dirty, inputs=steps.input_hashes("evaluate", run / paths.POLICY_FILE))
    data["provenance"] = prov
    write_text(path, json.dumps(data, indent=1, default=jsonable))
    return path


def restamp_legs(run: Path, step: str = "benchmark") -> Path:
    """The same for ``run/benchmark.csv.gz`` after :func:`verify_benchmark` re-drove every leg identically (or,
    a registered table's ``step``, e.g. ``"perturb"`` for ``run/perturbed.csv.gz``, after :func:`verify_table`):
    its ``commit``, ``dirty`` and
    ``inputs`` columns rewritten, every other cell kept as the text it was (the measured times included)."""
    import csv
    import gzip

    from vinepaper import provenance
    from vinepaper.experiments import steps
    from vinepaper.io import atomic_write

    path = run / steps.TABLES[step]
    rows = list(csv.reader(io.StringIO(gzip.decompress(path.read_bytes()).decode())))
    header = rows[0]
    commit, dirty = provenance.git_state()
    new = {"commit": commit, "dirty": str(bool(dirty)),
           "inputs": json.dumps(steps.input_hashes(step, run / paths.POLICY_FILE), sort_keys=True)}
    if "inputs" not in header:
        header.insert(header.index("versions") + 1 if "versions" in header else len(header), "inputs")
        for r in rows[1:]:
            r.insert(header.index("inputs"), "")
    at = {k: header.index(k) for k in new if k in header}
    for r in rows[1:]:
        for k, i in at.items():
            r[i] = new[k]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)

    def write(tmp):
        with open(tmp, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as gz:
            gz.write(buf.getvalue().encode())

    atomic_write(path, write)
    return path


def restamp_profile(checks: list[Check], runs: list[Path], *, all_legs: bool, log=print) -> list[Path]:
    """After :func:`verify_profile`: restamp each run whose every check was ``same`` (its leg table only when every
    leg was driven, ``all_legs``). Refused on a dirty checkout: a stamp must name a commit that holds the code."""
    from vinepaper import provenance
    from vinepaper.experiments import runtables

    commit, dirty = provenance.git_state()
    if dirty:
        raise RuntimeError("vinepaper verify --restamp records the commit that re-derived the results: commit your "
                           "change first (the checkout differs from its commit)")
    written = []
    for run in runs:
        rel = provenance.repo_path(run)
        mine = [c for c in checks if c.path.startswith(rel + "/")]
        tables = {step: spec.file for step, spec in runtables.REGISTRY.items()}
        ev = [c for c in mine if not c.path.endswith(".csv.gz")]
        legs = [c for c in mine if "benchmark.csv.gz" in c.path]
        if ev and all(c.status == "same" for c in ev):
            written.append(restamp_evaluation(run))
        for step, file in tables.items():
            got = [c for c in mine if c.path.endswith(file)]
            if got and all(c.status == "same" for c in got):
                written.append(restamp_legs(run, step))
        if legs and all_legs and all(c.status == "same" for c in legs):
            written.append(restamp_legs(run))
        elif legs and not all_legs:
            log(f"{rel}/benchmark.csv.gz: not restamped (a sample of legs proves nothing about the rest: use --all)")
    log(f"restamped {len(written)} file(s) at commit {commit[:7]}")
    return written
