"""Writing committed results again, or recording that they re-derived: :func:`rederive_profile` rewrites every
committed run's tables with the code in front of you (for an intended change of the evaluation code), and
:func:`restamp_profile` records, after ``vinepaper verify`` found every file the same, the commit and input hashes
that re-derived them; no number changes. :func:`restamp_from_history` records, without driving anything, a file a
step now reads that its results did not record, where git proves the file was the same when they were computed
(``vinepaper verify --restamp --from-history``)."""

from __future__ import annotations

import io
import json
from functools import lru_cache
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments.verify import Check, committed_runs, needs_aerial
from vinepaper.io import jsonable


class RestampRefused(RuntimeError):
    """A stamp that cannot be made as asked (a checkout that differs from its commit, --from-history alone)."""


def verify_command(profile: str, *, root: Path | None = None, only: list[str] | None = None, all_legs: bool = False,
                   benchmark: bool = True, update: bool = False, restamp: bool = False, from_history: bool = False,
                   cores: int = 1, log=print) -> int:
    """``vinepaper verify``: re-derive (``update``: write first), verify, and with ``restamp`` stamp what re-derived;
    with ``from_history`` too, stamp from git history instead, driving nothing (:func:`restamp_from_history`; the
    agent-free controllers' tables with the profile :data:`~vinepaper.experiments.controllercheck.CONTROLLERS_WITH`).
    ``cores``: runs checked at once (:func:`~vinepaper.experiments.verify.verify_profile`). Prints the summary
    line; returns the exit status (0 no difference, 1 differences, 2 missing or refused)."""
    import time

    from vinepaper import provenance
    from vinepaper.experiments.verify import verify_profile

    if from_history and not restamp:
        raise RestampRefused("--from-history is a way to --restamp: give both")
    if restamp and provenance.git_state()[1]:
        raise RestampRefused("--restamp: the checkout differs from its commit; commit first (a stamp names the commit "
                            "that re-derived the result)")
    t0 = time.perf_counter()
    if from_history:
        from vinepaper.experiments.controllercheck import CONTROLLERS_WITH

        counts = restamp_from_history(committed_runs(profile, root, only), log=log,
                                      controllers=profile == CONTROLLERS_WITH and root is None and only is None)
        return 2 if counts["refused"] else 0
    if update:
        rederive_profile(profile, root=root, only=only, log=log)
    if cores < 1:
        raise RestampRefused(f"--cores is how many runs are checked at once, at least 1; got {cores}")
    checks = verify_profile(profile, root=root, only=only, all_legs=all_legs, benchmark=benchmark, cores=cores)
    if restamp:
        restamp_profile(checks, committed_runs(profile, root, only), all_legs=all_legs, log=log)
    counts = {s: sum(c.status == s for c in checks) for s in ("same", "differs", "missing", "refused")}
    log(f"vinepaper verify --profile {profile}: {counts['differs']} differences, {counts['missing']} missing, "
        f"{counts['refused']} refused, {counts['same']} same ({time.perf_counter() - t0:.0f} s)")
    return 2 if counts["missing"] or counts["refused"] else (1 if counts["differs"] else 0)


def rederive_profile(profile: str, *, root: Path | None = None, only: list[str] | None = None, log=print) -> list[Path]:
    """Write every committed run's test evaluation (and its leg table, where it has one) again with the code in
    front of you: for an intended change of the evaluation code, after which ``verify`` reports no difference.
    Returns the files written."""
    import pandas as pd

    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import benchmarkrun, runtables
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
            benchmarkrun.benchmark_run(run, algo, world=world, log=log)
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
    from vinepaper import provenance
    from vinepaper.experiments import steps

    path = run / steps.TABLES[step]
    commit, dirty = provenance.git_state()
    return _rewrite_columns(path, {"commit": commit, "dirty": str(bool(dirty)), "inputs": json.dumps(
        steps.input_hashes(step, run / paths.POLICY_FILE), sort_keys=True)})


def _rewrite_columns(path: Path, new: dict[str, str]) -> Path:
    """``path`` (a gzipped table) with the columns of ``new`` set to its values in every row (``inputs`` added where
    it lacks one), every other cell kept as the text it was."""
    import csv
    import gzip

    from vinepaper.io import atomic_write

    text = gzip.decompress(path.read_bytes()).decode()
    rows = list(csv.reader(io.StringIO(text)))
    header = rows[0]
    if "inputs" not in header:
        header.insert(header.index("versions") + 1 if "versions" in header else len(header), "inputs")
        for r in rows[1:]:
            r.insert(header.index("inputs"), "")
    at = {k: header.index(k) for k in new if k in header}
    for r in rows[1:]:
        for k, i in at.items():
            r[i] = new[k]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\r\n" if "\r\n" in text else "\n").writerows(rows)  # the file's line ends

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
        raise RestampRefused("vinepaper verify --restamp records the commit that re-derived the results: commit your "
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


_FIX = "re-derive it (vinepaper verify --all --restamp)"


def _git(*args) -> bytes | None:
    import subprocess

    try:
        return subprocess.run(["git", *args], cwd=paths.ROOT, capture_output=True, check=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return None


@lru_cache(maxsize=256)
def commit_known(commit: str) -> bool:
    """Whether ``commit`` is a full commit id (40 hex digits, never a branch or an expression) in this clone's
    history (asked of git once per commit: many results share one)."""
    import re

    full = re.fullmatch(r"[0-9a-f]{40}", str(commit)) is not None
    return full and _git("cat-file", "-e", f"{commit}^{{commit}}") is not None


def file_at(commit: str, name: str) -> bytes | None:
    """The bytes of the repository file ``name`` at ``commit`` (a full commit id: :func:`commit_known`), None where
    the commit has no such file."""
    return _git("cat-file", "blob", f"{commit}:{name}") if commit_known(commit) else None


def inputs_from_history(recorded: dict, current: dict[str, str], commit: str, dirty, *, read=file_at,
                        known=commit_known):
    """What a result should record (``current``: what its step reads now, with the digests now), where its record
    ``recorded`` (computed at ``commit``) lacks some of those files and git shows each was the same at ``commit``:
    ``(current, "")``; ``(recorded, "")`` where it lacks none; or ``(None, why)`` where that cannot be shown (a file
    it recorded has changed since; it was computed in a checkout that differed from its commit, or at no commit of
    this clone's history; a file it lacks differed then, or was not in the commit), ``why`` naming the fix."""
    from vinepaper.experiments import steps

    changed = sorted(k for k in current if k in recorded and recorded[k] != current[k])
    if changed:
        return None, f"{', '.join(changed)} changed since it was computed: {_FIX}"
    missing = sorted(k for k in current if k not in recorded)
    if not missing:
        return recorded, ""
    if dirty is not False and str(dirty) != "False":
        return None, ("it was computed in a checkout that differed from its commit, so git cannot say what it read: "
                      + _FIX)
    if not known(commit):
        return None, (f"its commit {str(commit)[:12] or '(none)'} is not in this clone's history (a shallow clone: "
                      f"git fetch --unshallow; or a commit never kept): {_FIX}")
    for name in missing:
        data = read(commit, name)
        if data is None:
            return None, f"{name} is not in its commit {commit[:7]}: {_FIX}"
        try:
            then = steps.content_digest(data, name)
        except (SyntaxError, ValueError):  # not Python 3.11 source, or not UTF-8, at that commit
            return None, f"{name} at its commit {commit[:7]} cannot be read as code: {_FIX}"
        if then != current[name]:
            return None, f"{name} at its commit {commit[:7]} differs from now: {_FIX}"
    return dict(current), ""


def _from_history_one(path: Path, step: str, policy: Path | None, *, read=file_at, known=commit_known
                      ) -> tuple[str, str]:
    """``(status, detail)`` of one committed result: ``"current"``, ``"restamped"`` (its record completed; its commit
    kept: it names the code that computed the numbers) or ``"refused"`` (with why and the fix)."""
    import pandas as pd

    from vinepaper.experiments import steps
    from vinepaper.io import write_text

    current = steps.input_hashes(step, policy)
    try:
        if path.name == "evaluation.json":
            data = json.loads(path.read_text())
            prov = data.get("provenance") or {}
            rec, commit, dirty = prov.get("inputs"), prov.get("commit", ""), prov.get("dirty", True)
        else:
            t = pd.read_csv(path, usecols=lambda c: c in ("inputs", "commit", "dirty"), dtype=str,
                            keep_default_na=False)
            if any(c not in t or t[c].nunique(dropna=False) != 1 for c in ("inputs", "commit", "dirty")):
                return "refused", f"its rows do not record one commit and one input set: {_FIX}"
            rec, commit, dirty = json.loads(t["inputs"].iloc[0]), t["commit"].iloc[0], t["dirty"].iloc[0]
    except (OSError, ValueError) as exc:  # unreadable, or its record is not JSON
        return "refused", f"its record cannot be read ({type(exc).__name__}): {_FIX}"
    if not isinstance(rec, dict):
        return "refused", f"it records no input hashes: {_FIX}"
    new, why = inputs_from_history(rec, current, commit, dirty, read=read, known=known)
    if new is None:
        return "refused", why
    if new == rec:
        return "current", ""
    added = ", ".join(sorted(set(new) - set(rec)))
    if path.name == "evaluation.json":
        prov["inputs"] = dict(sorted(new.items()))
        write_text(path, json.dumps(data, indent=1, default=jsonable))
    else:
        _rewrite_columns(path, {"inputs": json.dumps(new, sort_keys=True)})
    return "restamped", f"{added} recorded as at {commit[:7]}"


def restamp_from_history(runs: list[Path], *, controllers: bool = False, log=print, read=file_at,
                         known=commit_known) -> dict[str, int]:
    """Every committed result of ``runs`` (and, with ``controllers``, the agent-free controllers' committed tables)
    whose step now reads a file it did not record: recorded, without driving anything, where git shows the file was
    the same at the commit that computed it (:func:`inputs_from_history`). Each result is logged as current,
    restamped or refused (with why and the fix); returns the counts."""
    from vinepaper import provenance
    from vinepaper.experiments import steps

    todo = []
    for run in runs:
        if (run / "evaluation.json").exists():
            todo.append((run / "evaluation.json", "evaluate", run / paths.POLICY_FILE))
        todo += [(run / f, s, run / paths.POLICY_FILE) for s, f in steps.TABLES.items() if (run / f).exists()]
    if controllers:
        from vinepaper.experiments import controllers as ct

        todo += [(f, "controllers", None) for name, c in ct.CONTROLLERS.items() if c.committed
                 for f in (ct.table_file(name, "validation"), ct.table_file(name, "benchmark")) if f.exists()]
    counts = {"current": 0, "restamped": 0, "refused": 0}
    for path, step, policy in todo:
        status, detail = _from_history_one(path, step, policy, read=read, known=known)
        counts[status] += 1
        if status != "current":
            log(f"{provenance.repo_path(path)}: {status}{': ' + detail if detail else ''}")
    log(f"from history: {counts['restamped']} restamped, {counts['refused']} refused, {counts['current']} current")
    return counts
