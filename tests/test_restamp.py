"""`vinepaper verify --restamp --from-history`: a file a step now reads that a committed result did not record is
recorded without driving anything, only where git shows it was the same at the commit that computed the result."""

import gzip
import io
import json
import shutil

import pandas as pd

from tests.conftest import ROOT
from vinepaper import paths
from vinepaper.experiments import restamp, steps

NEW = "vinepaper/experiments/evaluation.py"


def _read(files):
    """A stand-in for git: ``{(commit, name): bytes}``."""
    return lambda commit, name: files.get((commit, name))


def known(commit):
    return commit != "d" * 40  # every commit but d...d is in the stand-in's history


def _from(rec, cur, commit, dirty, files):
    return restamp.inputs_from_history(rec, cur, commit, dirty, known=known, read=_read(files))


def test_a_missing_input_is_recorded_only_where_it_was_the_same_at_the_results_commit():
    code = b"def f():\n    return 1\n"
    now = steps.content_digest(code, NEW)
    rec, cur = {"a.py": "1"}, {"a.py": "1", NEW: now}
    c = "c" * 40
    assert _from(rec, {"a.py": "1"}, c, False, {}) == (rec, "")  # nothing missing
    assert _from(rec, cur, c, "False", {(c, NEW): code}) == (cur, "")
    # a docstring or comment is not code: the digest is the code's
    assert _from(rec, cur, c, False, {(c, NEW): b'"""doc"""\ndef f():  # why\n    return 1\n'})[0] == cur
    new, why = _from(rec, cur, c, False, {(c, NEW): b"def f():\n    return 2\n"})
    assert new is None and f"{NEW} at its commit ccccccc differs from now" in why
    new, why = _from(rec, cur, c, False, {})
    assert new is None and why.startswith(f"{NEW} is not in its commit ccccccc")
    for dirty in (True, "True", ""):
        new, why = _from(rec, cur, c, dirty, {(c, NEW): code})
        assert new is None and "differed from its commit" in why
    new, why = _from({"a.py": "0"}, cur, c, False, {(c, NEW): code})
    assert new is None and "a.py changed since it was computed" in why  # a recorded file that changed: re-derive
    assert "verify --all --restamp" in why
    new, why = _from(rec, cur, "d" * 40, False, {("d" * 40, NEW): code})
    assert new is None and "not in this clone's history" in why and "--unshallow" in why
    new, why = _from(rec, cur, c, False, {(c, NEW): b"def (:\n"})
    assert new is None and "cannot be read as code" in why
    # what it records is what the step reads now: a file it no longer reads is dropped
    assert _from({**rec, "old.py": "9"}, cur, c, False, {(c, NEW): code})[0] == cur


def test_git_gives_a_files_bytes_at_a_full_commit_id_only():
    import subprocess

    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()
    assert restamp.commit_known(head)
    assert restamp.file_at(head, "pyproject.toml") == (ROOT / "pyproject.toml").read_bytes()
    assert restamp.file_at(head, "no/such/file") is None
    for not_an_id in ("HEAD", "main", head[:7], "--output=x", "0" * 40):  # a name or an expression is no record
        assert not restamp.commit_known(not_an_id) and restamp.file_at(not_an_id, "pyproject.toml") is None


def _older(tmp_path):
    """A copy of a committed run whose benchmark table and evaluation do not record ``NEW`` (as if computed before
    its step read it) and the bytes git would give for each file at their commits (the files as they are now)."""
    run = tmp_path / "quick" / "ppo-seed0"
    shutil.copytree(paths.PRETRAINED / "quick" / "ppo-seed0", run)
    for step, file in steps.TABLES.items():  # its other tables: not this test's
        if step != "benchmark":
            (run / file).unlink(missing_ok=True)
    raw = gzip.decompress((run / "benchmark.csv.gz").read_bytes()).decode()
    t = pd.read_csv(io.StringIO(raw), dtype=str, keep_default_na=False)
    # the files as they are now, but NEW: as if computed by this code before its step read NEW
    inputs = {k: v for k, v in steps.input_hashes("benchmark", run / paths.POLICY_FILE).items() if k != NEW}
    t["inputs"], t["dirty"] = json.dumps(inputs, sort_keys=True), "False"
    with gzip.open(run / "benchmark.csv.gz", "wt") as f:
        t.to_csv(f, index=False)
    ev = json.loads((run / "evaluation.json").read_text())
    ev["provenance"]["inputs"] = {k: v for k, v in steps.input_hashes("evaluate", run / paths.POLICY_FILE).items()
                                  if k != NEW}
    ev["provenance"]["dirty"] = False
    (run / "evaluation.json").write_text(json.dumps(ev, indent=1))
    commits = {t["commit"][0], ev["provenance"]["commit"]}
    return run, t, {(c, NEW): (paths.PACKAGE / "experiments" / "evaluation.py").read_bytes() for c in commits}


def test_a_run_is_restamped_from_history_with_its_commit_and_every_number_kept(tmp_path):
    run, before, files = _older(tmp_path)
    ev_before = json.loads((run / "evaluation.json").read_text())
    logged = []
    counts = restamp.restamp_from_history([run], known=known, read=_read(files), log=logged.append)
    assert counts["restamped"] == 2 and counts["refused"] == 0, logged  # the evaluation and the benchmark table
    t = pd.read_csv(run / "benchmark.csv.gz", dtype=str, keep_default_na=False)
    assert json.loads(t["inputs"][0]) == steps.input_hashes("benchmark", run / paths.POLICY_FILE)
    other = [c for c in t.columns if c != "inputs"]
    pd.testing.assert_frame_equal(t[other], before[other])  # the commit that computed it is kept, every cell the same
    ev = json.loads((run / "evaluation.json").read_text())
    assert ev["provenance"]["inputs"] == steps.input_hashes("evaluate", run / paths.POLICY_FILE)
    assert {k: v for k, v in ev.items() if k != "provenance"} == {k: v for k, v in ev_before.items()
                                                                   if k != "provenance"}
    assert ev["provenance"]["commit"] == ev_before["provenance"]["commit"]
    assert any("benchmark.csv.gz: restamped: vinepaper/experiments/evaluation.py recorded as at" in m for m in logged)
    again = restamp.restamp_from_history([run], known=known, read=_read({}), log=logged.append)
    assert again["restamped"] == 0 and again["refused"] == 0 and again["current"] >= 2  # nothing left to record


def test_a_run_whose_file_differed_then_is_refused_and_left_as_it_was(tmp_path):
    run, _, files = _older(tmp_path)
    table, ev = (run / "benchmark.csv.gz").read_bytes(), (run / "evaluation.json").read_bytes()
    changed = {k: b"def drive():\n    return None\n" for k in files}
    logged = []
    counts = restamp.restamp_from_history([run], known=known, read=_read(changed), log=logged.append)
    assert counts["refused"] == 2 and counts["restamped"] == 0
    assert (run / "benchmark.csv.gz").read_bytes() == table and (run / "evaluation.json").read_bytes() == ev
    assert any("differs from now: re-derive it" in m for m in logged)


def test_from_history_is_a_way_to_restamp(capsys):
    from vinepaper.experiments.cli import main

    assert main(["verify", "--profile", "quick", "--from-history"]) == 2
    assert "--from-history is a way to --restamp" in capsys.readouterr().err


def test_from_history_refuses_a_dirty_checkout(monkeypatch, capsys):
    from vinepaper import provenance
    from vinepaper.experiments.cli import main

    monkeypatch.setenv("VINEPAPER_COMMIT", "a" * 40)
    monkeypatch.setenv("VINEPAPER_DIRTY", "1")
    provenance.git_state.cache_clear()
    try:
        assert main(["verify", "--profile", "quick", "--restamp", "--from-history"]) == 2
        assert "commit first" in capsys.readouterr().err
    finally:
        provenance.git_state.cache_clear()


def test_a_table_whose_rows_disagree_is_refused(tmp_path):
    run, t, files = _older(tmp_path)
    t.loc[t.index[::2], "dirty"] = ""  # half its rows record no checkout state
    with gzip.open(run / "benchmark.csv.gz", "wt") as f:
        t.to_csv(f, index=False)
    status, why = restamp._from_history_one(run / "benchmark.csv.gz", "benchmark", run / paths.POLICY_FILE,
                                            read=_read(files), known=known)
    assert status == "refused" and "one commit and one input set" in why
