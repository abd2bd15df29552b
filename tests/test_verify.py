"""`vinepaper verify`: committed results re-derive bit for bit, and every kind of damage is named with its fix."""

from __future__ import annotations

import io
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.xdist_group("verify")  # one worker builds the committed-run fixture


@pytest.fixture(scope="module")
def world():
    from vinepaper.sim.world import World

    return World("synthetic")


@pytest.fixture(scope="module")
def committed(tmp_path_factory, world):
    """A committed-looking profile: PPO seed 0's policy, evaluated on the synthetic vineyard, with a leg table of
    the scenarios verify samples."""
    from vinepaper import provenance
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments.evaluation import evaluate_run
    from vinepaper.experiments.runtables import _k_sweep, finish
    from vinepaper.experiments.verify import SAMPLE_CONTROLLERS, sample_scenarios

    root = tmp_path_factory.mktemp("pre")
    run = root / "quick" / "ppo-seed0"
    run.mkdir(parents=True)
    for f in ("policy.safetensors", "config.json"):
        shutil.copy(ROOT / "pretrained" / "quick" / "ppo-seed0" / f, run / f)
    evaluate_run(run, "ppo", profile="quick", seed=0, world=world)
    assert json.loads((run / "evaluation.json").read_text())["provenance"]["policy_sha256"] == \
        provenance.sha256_file(run / "policy.safetensors")
    from vinepaper.agents import load_policy

    scen = sample_scenarios(eb.scenarios_for(world))
    pol = load_policy("ppo", run / "policy.safetensors")
    rows = []
    for c, k in SAMPLE_CONTROLLERS:
        for r in eb.leg_rows(eb.run_legs(pol, scen, c, k_m=k or 2.0), scen, ms_per_step=0.5):
            rows.append({"controller": c, "k_m": k if k is not None else float("nan"), **r})
    table = pd.DataFrame(rows)
    table["bench_id"] = eb.bench_id(**_k_sweep(table))  # the id of the protocol with the spacings it was driven at
    finish(table, run, "ppo", "benchmark", world)
    return root


def _copy(committed, tmp_path):
    dst = tmp_path / "pre"
    shutil.copytree(committed, dst)
    return dst, dst / "quick" / "ppo-seed0"


def _verify(root, capsys, *extra):
    from vinepaper.experiments.cli import main

    rc = main(["verify", "--profile", "quick", "--root", str(root), *extra])
    return rc, capsys.readouterr()


@pytest.mark.slow
def test_a_fresh_evaluation_verifies_the_same_with_other_threads(committed, capsys):
    rc, out = _verify(committed, capsys, "--threads", "2")
    assert rc == 0, out.out
    assert "0 differences, 0 missing, 0 refused" in out.out
    assert "benchmark.csv.gz: " in out.out and "legs re-driven" in out.out
    rc, out = _verify(committed, capsys, "--threads", "1", "--no-benchmark")
    assert rc == 0 and "benchmark.csv.gz" not in out.out


@pytest.mark.slow
def test_verify_on_two_cores_says_what_one_core_says(committed, tmp_path, capsys):
    """``--cores 2`` checks two runs at once, each in a process of its own: the same verdicts, in the same order."""
    root, run = _copy(committed, tmp_path)
    shutil.copytree(run, run.parent / "ppo-seed1")

    def lines(out):  # the verdicts, without the summary line's wall time
        return [line for line in out.out.splitlines() if not line.startswith("vinepaper verify --profile")]

    rc1, one = _verify(root, capsys, "--cores", "1")
    rc2, two = _verify(root, capsys, "--cores", "2")
    assert rc1 == rc2 and lines(one) == lines(two), (one.out, two.out)
    assert sum("ppo-seed1" in line for line in lines(two)) >= 2 and sum("ppo-seed0" in line for line in lines(two)) >= 2
    rc, bad = _verify(root, capsys, "--cores", "0")
    assert rc == 2 and "--cores is how many runs are checked at once" in bad.err


@pytest.mark.slow
def test_a_tampered_evaluation_names_the_field_and_both_values(committed, tmp_path, capsys):
    root, run = _copy(committed, tmp_path)
    ev = json.loads((run / "evaluation.json").read_text())
    real = ev["rows"][0]["n_steps"]
    ev["rows"][0]["n_steps"] = real + 1
    (run / "evaluation.json").write_text(json.dumps(ev))
    rc, out = _verify(root, capsys, "--no-benchmark")
    assert rc == 1
    assert f"rows[0].n_steps: committed {real + 1}, now {real}" in out.out


@pytest.mark.slow
def test_a_tampered_trace_and_leg_table_are_named(committed, tmp_path, capsys):
    from vinepaper.sim.trace import load_trace, save_trace

    root, run = _copy(committed, tmp_path)
    tr = load_trace(run / "trace-1.npz")
    tr.states[5, 0] += 1e-12
    save_trace(tr, run / "trace-1.npz")
    t = pd.read_csv(run / "benchmark.csv.gz")
    t.loc[0, "collision_steps"] += 1
    t.loc[:, "plan_ms"] += 3.0  # measurements are not compared
    t.to_csv(run / "benchmark.csv.gz", index=False)
    rc, out = _verify(root, capsys)
    assert rc == 1
    assert "trace-1.npz: states[5, 0]: committed" in out.out
    assert "benchmark.csv.gz: raw" in out.out and "collision_steps: committed" in out.out


def test_a_policy_that_changed_after_its_evaluation_is_refused(committed, tmp_path, capsys):
    root, run = _copy(committed, tmp_path)
    shutil.copy(ROOT / "pretrained" / "quick" / "ppo-seed1" / "policy.safetensors", run / "policy.safetensors")
    rc, out = _verify(root, capsys)
    assert rc == 2
    assert "refused" in out.out and "the policy changed after it was evaluated" in out.out
    assert "the policy changed after it was driven" in out.out


def test_missing_and_broken_files_are_named_with_the_fix(committed, tmp_path, capsys):
    root, run = _copy(committed, tmp_path)
    (run / "evaluation.json").unlink()
    (run / "benchmark.csv.gz").write_text("not, a\nleg table")
    rc, out = _verify(root, capsys)
    assert rc == 2
    assert "missing  " in out.out and "re-evaluate: vinepaper results" in out.out
    assert "refused" in out.out and "vinepaper benchmark --algo ppo --seed 0" in out.out
    rc, out = _verify(root, capsys, "--runs", "sac-seed9")
    assert rc == 2 and "no committed run 'sac-seed9'" in out.err
    rc, out = _verify(tmp_path / "nowhere", capsys)
    assert rc == 2 and "no committed runs for profile" in out.err


@pytest.mark.slow
def test_update_rewrites_what_differs(committed, tmp_path, capsys):
    root, run = _copy(committed, tmp_path)
    ev = json.loads((run / "evaluation.json").read_text())
    ev["rows"][0]["collision_steps"] += 7
    (run / "evaluation.json").write_text(json.dumps(ev))
    (run / "benchmark.csv.gz").unlink()  # a run without a leg table keeps none
    rc, out = _verify(root, capsys, "--update")
    assert rc == 0, out.out
    assert not (run / "benchmark.csv.gz").exists()


@pytest.mark.slow
def test_restamp_records_the_code_that_re_derived_a_result_and_moves_no_number(committed, tmp_path, capsys,
                                                                               monkeypatch):
    import gzip

    from vinepaper import provenance
    from vinepaper.experiments import steps
    from vinepaper.experiments.restamp import restamp_legs

    root, run = _copy(committed, tmp_path)
    ev = json.loads((run / "evaluation.json").read_text())
    ev["provenance"]["inputs"]["vinepaper/sim/mdp.py"] = "0" * 64  # as if computed by an older mdp.py
    ev["provenance"]["commit"] = "f" * 40
    (run / "evaluation.json").write_text(json.dumps(ev, indent=1))
    monkeypatch.setenv("VINEPAPER_COMMIT", "a" * 40)
    try:
        monkeypatch.setenv("VINEPAPER_DIRTY", "1")
        provenance.git_state.cache_clear()
        rc, out = _verify(root, capsys, "--no-benchmark", "--restamp")
        assert rc == 2 and "commit first" in out.err
        assert json.loads((run / "evaluation.json").read_text()) == ev  # nothing written
        monkeypatch.setenv("VINEPAPER_DIRTY", "0")
        provenance.git_state.cache_clear()
        rc, out = _verify(root, capsys, "--no-benchmark", "--restamp")
        assert rc == 0, out.out + out.err
        new = json.loads((run / "evaluation.json").read_text())
        assert new["provenance"]["commit"] == "a" * 40 and new["provenance"]["dirty"] is False
        assert new["provenance"]["inputs"] == steps.input_hashes("evaluate", run / "policy.safetensors")
        assert new["rows"] == ev["rows"] and new["segments"] == ev["segments"]
        # a leg table: the three stamp columns rewritten, every other cell the same text
        before = gzip.decompress((run / "benchmark.csv.gz").read_bytes()) if \
            (run / "benchmark.csv.gz").read_bytes()[:2] == b"\x1f\x8b" else (run / "benchmark.csv.gz").read_bytes()
        restamp_legs(run)
        old_t = pd.read_csv(io.BytesIO(before), dtype=str, keep_default_na=False)
        new_t = pd.read_csv(run / "benchmark.csv.gz", dtype=str, keep_default_na=False)
        assert list(new_t.columns) == list(old_t.columns)
        same = [c for c in old_t.columns if c not in ("commit", "dirty", "inputs")]
        pd.testing.assert_frame_equal(old_t[same], new_t[same])
        assert set(new_t["commit"]) == {"a" * 40} and set(new_t["dirty"]) == {"False"}
        assert json.loads(new_t["inputs"][0]) == steps.input_hashes("benchmark", run / "policy.safetensors")
    finally:
        provenance.git_state.cache_clear()


def test_first_difference_is_exact():
    from vinepaper.experiments.verify import first_difference

    assert first_difference({"a": [1.0, float("nan")]}, {"a": [1.0, float("nan")]}) is None
    assert first_difference({"a": 0.1 + 0.2}, {"a": 0.3}) == "a: committed 0.30000000000000004, now 0.3"
    assert first_difference([1, 2], [1]) == "the file: committed 2 entries, now 1"
    assert "b: absent in the committed file" in first_difference({}, {"b": 1})
    np.testing.assert_equal(first_difference({"x": {"y": 1}}, {"x": {"y": 1}}), None)


@pytest.mark.slow
def test_the_committed_results_re_derive_one_run_per_agent_family(aerial_path, capsys):
    """CI's sample of `vinepaper verify`: one committed run per agent family (SB3's PPO, recurrent SAC, recurrent
    TD3 with demonstrations) re-derives bit for bit, test evaluation and a sample of benchmark legs."""
    rc, out = _verify(ROOT / "pretrained", capsys, "--runs", "ppo-seed0,sac-seed1,td3_bc-seed2")
    assert rc == 0, out.out
    lines = [ln for ln in out.out.splitlines() if ln.startswith(("same", "differs", "missing", "refused"))]
    assert all(ln.startswith("same     ") for ln in lines) and "0 differences, 0 missing, 0 refused" in out.out
    core = [ln for ln in lines if ln.endswith("evaluation.json") or "traces" in ln or "benchmark.csv.gz" in ln]
    assert len(core) == 9  # evaluation, traces and legs of each of the three runs (then their other tables)


def test_bench_verify_runs_tiny(aerial_path, capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_verify", ROOT / "benchmarks" / "bench_verify.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--runs", "ppo-seed1", "--no-benchmark"])
    out = capsys.readouterr().out
    assert out.startswith("CPU: ")
    (row,) = [line.split() for line in out.splitlines() if line.startswith("ppo-seed1")]
    same, total = (int(v) for v in row[-1].split("/"))
    assert float(row[1]) > 0 and float(row[2]) > 0 and same == total >= 2  # evaluation and traces (then its tables)


@pytest.mark.slow
def test_perturbed_rollouts_re_derive_and_a_tampered_one_is_named(committed, tmp_path, capsys, world):
    from vinepaper.experiments.perturbed import RESULT_FILE, perturb_run

    root, run = _copy(committed, tmp_path)
    perturb_run(run, "ppo", k=2, world=world, log=lambda *_: None)
    rc, out = _verify(root, capsys)
    assert rc == 0 and f"{RESULT_FILE}: 4 perturbed rollouts re-driven (k = 2, seed = 0)" in out.out, out.out
    table = pd.read_csv(run / RESULT_FILE)
    real = int(table.loc[3, "n_steps"])
    table.loc[3, "n_steps"] = real + 7
    table.to_csv(run / RESULT_FILE, index=False)
    rc, out = _verify(root, capsys)
    assert rc == 1 and f"rollout 1: n_steps: committed {real + 7}, now {real}" in out.out, out.out


def test_mppis_committed_benchmark_legs_re_derive_and_a_tampered_leg_is_named(aerial_path, tmp_path, monkeypatch):
    """`vinepaper verify --profile quick` drives a sample of MPPI's committed benchmark legs again (one scenario of
    each kind) with the settings the table records: the same rows; a tampered leg is named."""
    from vinepaper.experiments import controllers as ct
    from vinepaper.experiments.controllercheck import verify_controllers
    from vinepaper.sim.world import World

    world = World("aerial")
    (check,) = verify_controllers(world)
    assert check.status == "same" and "legs re-driven" in check.detail, check.line()
    committed = pd.read_csv(ct.table_file("mppi", "benchmark"), dtype={"scenario": str}, float_precision="round_trip")
    sampled = check.detail.split("(")[1].rstrip(")").split(", ")
    bad = committed.copy()
    first = bad.index[bad["scenario"] == sampled[0]][0]
    bad.loc[first, "n_steps"] += 1
    bad.to_csv(tmp_path / "mppi-benchmark.csv.gz", index=False)
    monkeypatch.setattr(ct, "table_file", lambda name, what: tmp_path / f"{name}-{what}.csv.gz")
    (check,) = verify_controllers(world)
    assert check.status == "differs" and "n_steps" in check.detail and "vinepaper controllers" in check.detail
    (tmp_path / "mppi-benchmark.csv.gz").unlink()
    assert verify_controllers(world)[0].status == "missing"


@pytest.mark.slow
def test_a_sampled_leg_that_differs_only_in_the_samples_batch_is_judged_in_the_tables_batch(world, tmp_path,
                                                                                          monkeypatch):
    """A recurrent policy's unrounded state can carry a smaller batch's last-bit difference until a torque rounds
    the other way; the table was driven as one batch of all its legs, so verify judges a sampled leg that differs
    there: the same when only the sample's batch differs, a difference when the table's batch differs too."""
    from vinepaper.agents import load_policy
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import verify
    from vinepaper.experiments.runtables import _k_sweep, finish

    run = tmp_path / "quick" / "ppo-seed0"
    run.mkdir(parents=True)
    shutil.copy(ROOT / "pretrained" / "quick" / "ppo-seed0" / "policy.safetensors", run)
    scenarios = eb.scenarios_for(world)
    sample = verify.sample_scenarios(scenarios)
    batch = [sc for sc in scenarios if sc in sample or sc is scenarios[1]]
    assert len(batch) == len(sample) + 1
    rows = [{"controller": "raw", "k_m": float("nan"), **r}
            for r in eb.leg_rows(eb.run_legs(load_policy("ppo", run / "policy.safetensors"), batch, "raw"), batch)]
    table = pd.DataFrame(rows)
    table["bench_id"] = eb.bench_id(**_k_sweep(table))
    finish(table, run, "ppo", "benchmark", world)
    real = eb.run_legs
    calls = []

    def batch_dependent(policy, scs, *a, **kw):  # the first leg ends 1 mm further in a batch smaller than the table's
        calls.append(len(scs))
        out = real(policy, scs, *a, **kw)
        if len(scs) < len(batch):
            out[0].points[-1, 0] += 1e-3
        return out

    monkeypatch.setattr(eb, "run_legs", batch_dependent)
    (check,) = verify.verify_benchmark(run, "ppo", world)
    assert check.status == "same" and "differed when driven in the sample's batch" in check.detail, check.line()
    assert calls == [len(sample), len(batch)]
    t = pd.read_csv(run / "benchmark.csv.gz")
    t.loc[0, "collision_steps"] += 1  # the first sampled leg, now wrong in every batch
    t.to_csv(run / "benchmark.csv.gz", index=False)
    (check,) = verify.verify_benchmark(run, "ppo", world)
    assert check.status == "differs" and "collision_steps: committed" in check.detail, check.line()
    t = t[t["scenario"] != sample[0].name]  # a sampled scenario's legs gone from the table: never judged the same
    t.to_csv(run / "benchmark.csv.gz", index=False)
    (check,) = verify.verify_benchmark(run, "ppo", world)
    assert check.status == "differs" and "the table holds" in check.detail, check.line()


def test_a_table_is_driven_again_on_the_map_it_records_not_its_runs_evaluation_map(monkeypatch):
    """A run evaluated on the synthetic map may have tables driven on the aerial one (and back): each table is
    re-derived on the map of its own ``map`` column."""
    from types import SimpleNamespace

    from vinepaper.experiments import verify

    monkeypatch.setattr(verify, "_WORKER_WORLDS", {})  # no World left cached for other tests
    on_aerial = SimpleNamespace(is_aerial=True, map_name="aerial")
    assert verify._world_of(pd.DataFrame({"map": ["aerial"] * 3}), on_aerial) is on_aerial
    assert verify._world_of(pd.DataFrame({"x": [1]}), on_aerial) is on_aerial  # no map column: the run's
    other = verify._world_of(pd.DataFrame({"map": ["synthetic", "synthetic"]}), on_aerial)
    assert other is not on_aerial and not other.is_aerial
    assert verify._world_of(pd.DataFrame({"map": ["synthetic"]}), on_aerial) is other  # built once
    assert verify._world_of(pd.DataFrame({"map": [np.nan, "aerial"]}), on_aerial) is on_aerial
    for bad in (["aerial", "synthetic"], ["moon"]):
        with pytest.raises(ValueError, match="one table is driven on one map"):
            verify._world_of(pd.DataFrame({"map": bad}), on_aerial)
