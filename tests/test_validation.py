"""Choices made on validation data: the validation table of a run (driven, verified, collected), the hybrid's k
chosen from it on hand-computed cases, and the benchmark's hybrid claims judged at that k, never the benchmark's
own best."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from tests.conftest import ROOT
from vinepaper.analysis import benchmarkclaims
from vinepaper.analysis import generalisation as gen
from vinepaper.experiments import runtables
from vinepaper.experiments import validation as ev


def _legs(spec):
    """Validation rows from ``{(algo, seed, k): finished flags}`` (k None: raw)."""
    rows = []
    for (algo, seed, k), flags in spec.items():
        for i, f in enumerate(flags):
            rows.append({"profile": "quick", "algo": algo, "seed": seed, "controller": "raw" if k is None else "hybrid",
                         "k_m": np.nan if k is None else float(k), "scenario": f"v{i}", "leg": 0, "finished": f})
    return pd.DataFrame(rows)


def test_choose_k_pools_seeds_and_breaks_ties_toward_the_larger_k():
    val = _legs({("sac", 0, 1): [1, 1, 0], ("sac", 1, 1): [1, 0, 0],   # k = 1: 3 of 6
                 ("sac", 0, 2): [1, 1, 1], ("sac", 1, 2): [0, 0, 0],   # k = 2: 3 of 6 (tie with 1 and 3)
                 ("sac", 0, 3): [1, 0, 1], ("sac", 1, 3): [1, 0, 0],   # k = 3: 3 of 6
                 ("sac", 0, 4): [0, 0, 0], ("sac", 1, 4): [1, 0, 0],   # k = 4: 1 of 6
                 ("sac", 0, None): [1, 1, 1], ("sac", 1, None): [1, 1, 1],  # raw: never a candidate
                 ("ppo", 0, 1): [1, 1], ("ppo", 0, 5): [1, 0]})
    val["finished"] = val["finished"].astype(bool)
    chosen = gen.choose_k(val).set_index("algo")
    assert chosen.loc["sac", "k_m"] == 3.0 and chosen.loc["sac", "tied"] == "2/1"
    assert chosen.loc["sac", "legs_finished_pct"] == 50.0 and chosen.loc["sac", "legs"] == 6
    assert chosen.loc["sac", "seeds"] == 2
    assert chosen.loc["ppo", "k_m"] == 1.0 and chosen.loc["ppo", "legs_finished_pct"] == 100.0
    assert chosen.loc["ppo", "tied"] == ""
    with pytest.raises(ValueError, match="no hybrid legs"):
        gen.choose_k(val[val["controller"] == "raw"])


def _benchmark_legs(n: int = 20):
    """Benchmark legs (one leg per scenario, one seed) where SAC's hybrid finishes every leg at k = 1, a quarter at
    k = 3, and SAC on the raw waypoints half of them; the tracker every one."""
    rows = []
    for controller, k, done in (("raw", None, lambda i: i % 2 == 0), ("hybrid", 1.0, lambda i: True),
                                ("hybrid", 3.0, lambda i: i % 4 == 0), ("tracker", None, lambda i: True)):
        for i in range(n):
            rows.append({"profile": "quick" if controller != "tracker" else "planner",
                         "algo": "sac" if controller != "tracker" else "tracker", "seed": 0,
                         "controller": controller, "k_m": np.nan if k is None else k, "kind": "aerial",
                         "scenario": f"b{i:02d}", "leg": 0, "finished": bool(done(i)), "path_length_m": 5.0,
                         "avg_impassability_pct": 10.0, "max_impassability_pct": 20.0, "n_steps": 100,
                         "collision_steps": 0, "plan_ms": 1.0, "inference_ms": 1.0})
    return pd.DataFrame(rows)


def test_the_hybrid_is_judged_at_the_k_chosen_on_validation_not_at_the_benchmarks_best():
    legs = _benchmark_legs()
    ctrl = gen.controller_table(legs)
    chosen = pd.DataFrame([{"profile": "quick", "algo": "sac", "k_m": 3.0, "legs_finished_pct": 80.0}])
    claims = {c.claim.split(":")[0] if ":" in c.claim else c.claim: c
              for c in benchmarkclaims.claim_hybrid(ctrl, chosen, legs)}
    sac = claims["SAC"]
    assert sac.holds is False and sac.values["chosen k [m]"] == 3.0  # 25 % < raw's 50 %, and surely
    assert sac.values["hybrid k=3 m %"] == 25.0 and sac.values["raw %"] == 50.0
    assert sac.values["difference [points]"] == -25.0
    (vs_tracker,) = [c for c in claims.values() if "tracker" in c.claim]
    assert vs_tracker.holds is False and vs_tracker.values["its hybrid k=3 m on the benchmark %"] == 25.0
    at = gen.at_chosen_k(ctrl, chosen)
    kept = sorted(zip(at["controller"], at["k_m"].fillna(0), strict=True))
    assert kept == [("hybrid", 3.0), ("raw", 0.0), ("tracker", 0.0)]
    # the benchmark's own best (k = 1, 100 %) would have said the opposite: the choice is what decides
    chosen_best = chosen.assign(k_m=1.0)
    assert {c.holds for c in benchmarkclaims.claim_hybrid(ctrl, chosen_best, legs)} == {True}
    # no validation table, or no leg rows to draw intervals from: not judged
    assert {c.holds for c in benchmarkclaims.claim_hybrid(ctrl, None, legs)} == {None}
    assert {c.holds for c in benchmarkclaims.claim_hybrid(ctrl, chosen_best, None)} == {None}
    # four scenarios: a difference of one scenario's leg is within the resampling's reach of 0: not judged
    few = _benchmark_legs(4)
    (sac4,) = [c for c in benchmarkclaims.claim_hybrid(gen.controller_table(few), chosen_best, few)
               if c.claim.startswith("SAC")]
    assert sac4.values["difference [points]"] == 50.0 and sac4.holds is None


def test_a_paired_difference_of_legs_finished_by_hand():
    a = pd.DataFrame({"seed": [0, 0, 1, 1], "scenario": ["x", "y", "x", "y"], "finished": [True, True, True, False]})
    b = a.assign(finished=[True, False, False, False])
    d, lo, hi = gen.legs_finished_difference_ci(a, b, reps=4000)
    assert d == 50.0 and lo <= d <= hi and hi <= 100.0
    same = gen.legs_finished_difference_ci(a, a)
    assert same == (0.0, 0.0, 0.0)  # paired: the same legs differ by nothing in every resample
    assert all(np.isnan(gen.legs_finished_difference_ci(a, b.assign(seed=9))))  # no common cell


@pytest.fixture(scope="module")
def world():
    from vinepaper.sim.world import World

    return World("synthetic")


@pytest.mark.slow
def test_a_validation_table_is_driven_verified_and_a_tampered_row_named(tmp_path, capsys, world):
    """One validation vineyard instead of sixteen (a profile's setting, as smoke's two): verify reads the number
    back from the table and drives the same legs."""
    from vinepaper import provenance
    from vinepaper.experiments.cli import main
    from vinepaper.experiments.evaluation import evaluate_run

    run = tmp_path / "pre" / "quick" / "ppo-seed0"
    run.mkdir(parents=True)
    for f in ("policy.safetensors", "config.json"):
        shutil.copy(ROOT / "pretrained" / "quick" / "ppo-seed0" / f, run / f)
    evaluate_run(run, "ppo", profile="quick", seed=0, world=world)
    table = ev.validation_run(run, "ppo", world=world, n_synthetic=1, log=lambda *_: None)
    n_legs = ev.scenarios_for(world, 1)[0].n_legs
    assert len(table) == n_legs * (1 + 5) and set(table["controller"]) == {"raw", "hybrid"}
    assert sorted(table["k_m"].dropna().unique()) == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert set(table["policy_sha256"]) == {provenance.sha256_file(run / "policy.safetensors")}
    assert set(table["map"]) == {"synthetic"} and set(table["seed"]) == {0}
    rc = main(["verify", "--profile", "quick", "--root", str(tmp_path / "pre")])
    out = capsys.readouterr().out
    assert rc == 0 and f"validation.csv.gz: {len(table)} validation legs re-driven" in out, out
    saved = pd.read_csv(run / ev.RESULT_FILE)
    real = int(saved.loc[2, "n_steps"])
    saved.loc[2, "n_steps"] = real + 3
    saved.to_csv(run / ev.RESULT_FILE, index=False)
    rc = main(["verify", "--profile", "quick", "--root", str(tmp_path / "pre")])
    out = capsys.readouterr().out
    assert rc == 1 and f"n_steps: committed {real + 3}, now {real}" in out, out


def test_collect_reads_a_current_table_drives_a_missing_one_and_names_the_command(tmp_path, monkeypatch):
    run = tmp_path / "ppo-seed0"
    run.mkdir()
    calls = []

    def fake(run_dir, algo, **kw):
        calls.append(kw["write"])
        return pd.DataFrame([{"algo": algo, "map": "synthetic", "finished": True}])

    monkeypatch.setattr(ev, "validation_run", fake)
    with pytest.raises(FileNotFoundError, match="vinepaper validate --algo ppo --seed 0 --profile smoke"):
        runtables.collect("validate", tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic",
                          compute_missing=False)
    out = runtables.collect("validate", tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic")
    assert calls == [True] and out["finished"].iloc[0]  # missing: driven (and written: not committed)
    pd.DataFrame([{"algo": "ppo", "map": "synthetic", "finished": False}]).to_csv(run / ev.RESULT_FILE, index=False)
    out = runtables.collect("validate", tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic")
    assert calls == [True] and not out["finished"].iloc[0]  # current: read as it is
    pd.DataFrame([{"algo": "ppo", "map": "aerial", "finished": False}]).to_csv(run / ev.RESULT_FILE, index=False)
    runtables.collect("validate", tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic")
    assert calls == [True, True]  # from another map: driven again


def test_every_registered_table_has_its_step_command_and_published_file():
    from vinepaper.experiments import pretrained, steps
    from vinepaper.experiments.cli import COMMANDS, build_parser

    parser = build_parser()
    for step, spec in runtables.REGISTRY.items():
        assert step in steps.STEPS and spec.file == steps.TABLES[step]
        assert step in COMMANDS and spec.file in pretrained.TABLES
        assert parser.parse_args([step, "--algo", "sac", "--seed", "1"]).command == step
        assert callable(getattr(__import__(f"vinepaper.experiments.{spec.module}", fromlist=["x"]), spec.function))
    with pytest.raises(ValueError, match="unknown run table 'nope': one of benchmark, perturb, crops, validate"):
        runtables.get("nope")
    from vinepaper.profiles import load_profile

    assert runtables.get("validate").settings_for(load_profile("smoke")) == {"n_synthetic": 2, "k_sweep": (2.0,)}
    assert runtables.get("validate").settings_for(load_profile("quick")) == {"n_synthetic": ev.N_SYNTHETIC,
                                                                           "k_sweep": ev.eb.K_SWEEP}


def test_the_synthetic_validation_vineyards_are_the_same_with_and_without_the_aerial_map(aerial_path):
    from vinepaper.sim.terrain import load_passability
    from vinepaper.sim.validation import validation_scenarios

    with_map = [s for s in validation_scenarios(load_passability(aerial_path)) if s.kind == "synthetic"]
    without = validation_scenarios(None)
    assert [(s.name, s.waypoints.tolist()) for s in with_map] == [(s.name, s.waypoints.tolist()) for s in without]
    assert len(without) == 16


# ------------------------------------------------------------------------------ fresh training-route episodes
def test_fresh_episodes_are_the_single_rollouts_from_headings_of_their_own_stream():
    from vinepaper.agents.scripted import ScriptedAgent
    from vinepaper.experiments import fresh as ef
    from vinepaper.experiments.evaluation import rollout
    from vinepaper.sim.mdp import MDPParams
    from vinepaper.sim.tasks import make_task

    task, params, agent = make_task("synthetic"), MDPParams(max_steps=120), ScriptedAgent()
    rows = ef.fresh_episodes(agent, task, params, n=2)
    n_routes = sum(len(s.routes_m) for s in task.segments)
    assert len(rows) == n_routes * 2 * 2 and {r["direction"] for r in rows} == {"forward", "back"}
    assert all(-np.pi <= r["heading"] < np.pi for r in rows) and len({r["heading"] for r in rows}) == len(rows)
    assert rows == ef.fresh_episodes(agent, task, params, n=2)  # one seed, one set of episodes
    eval_rng = np.random.default_rng(12345)  # the periodic evaluation's headings are not these
    assert rows[0]["heading"] != float(eval_rng.uniform(-np.pi, np.pi))
    for r in (rows[0], rows[3], rows[-1]):
        k = [s.name for s in task.segments].index(r["segment"])
        a, b = task.segments[k].routes_m[r["route"]]
        start, goal = (a, b) if r["direction"] == "forward" else (b, a)
        tr = rollout(agent, task.maps, np.stack([start, goal]), theta0=r["heading"], params=params,
                     until="episode", map_id=k)
        assert (tr.success, tr.end_reason, len(tr.actions)) == (r["success"], r["end_reason"], r["n_steps"])
        assert r["max_steps"] == 120
    with pytest.raises(ValueError, match="whole number of episodes"):
        ef.fresh_episodes(agent, task, params, n=0)


def test_fresh_table_sets_the_selection_score_beside_the_fresh_success_with_its_interval():
    from vinepaper.analysis.learning import fresh_summary, fresh_table
    from vinepaper.analysis.stats import wilson_interval

    learned = pd.DataFrame({"algo": ["sac", "sac"], "seed": [0, 1], "best_success": [0.9, 0.5]})
    fresh = pd.DataFrame({"algo": ["sac"] * 8, "seed": [0] * 4 + [1] * 4,
                          "success": [True, True, True, False, True, True, False, False]})
    per_seed = fresh_table(learned, fresh).set_index("seed")
    assert per_seed.loc[0, "selection_score_pct"] == 90.0 and per_seed.loc[0, "fresh_success_pct"] == 75.0
    lo, hi = wilson_interval(3, 4)
    assert (per_seed.loc[0, "fresh_ci_low"], per_seed.loc[0, "fresh_ci_high"]) == (round(100 * lo, 1),
                                                                                   round(100 * hi, 1))
    assert per_seed.loc[1, "fresh_success_pct"] == 50.0 and per_seed.loc[1, "fresh_episodes"] == 4
    (row,) = fresh_summary(per_seed.reset_index()).to_dict("records")
    assert row["seeds below their selection score"] == 1  # seed 0: 75 < 90; seed 1: 50 = 50 is not below
    assert row["selection score (median)"] == "70.0 %" and row["fresh success (median)"] == "62.5 %"
    lo, hi = wilson_interval(5, 8)
    assert row["fresh success (pooled, 95 % CI)"] == f"62.5 % [{100 * lo:.1f}-{100 * hi:.1f}]"


@pytest.mark.slow
def test_a_fresh_table_is_driven_and_verified(tmp_path, world):
    from vinepaper.experiments import fresh as ef
    from vinepaper.experiments.verify import verify_table

    run = tmp_path / "quick" / "sac-seed0"
    run.mkdir(parents=True)
    for f in ("policy.safetensors", "config.json"):
        shutil.copy(ROOT / "pretrained" / "quick" / "sac-seed0" / f, run / f)
    table = ef.fresh_run(run, "sac", world=world, n=2, log=lambda *_: None)
    assert len(table) == 2 * 2 * sum(len(s.routes_m) for s in world.task.segments)
    assert set(table["max_steps"]) == {1000} and set(table["map"]) == {"synthetic"}
    (check,) = verify_table(run, "sac", world, "fresh")
    assert check.status == "same" and "(n = 2, max_steps = 1000)" in check.detail, check.line()
    saved = pd.read_csv(run / ef.RESULT_FILE)
    saved.loc[1, "success"] = not saved.loc[1, "success"]
    saved.to_csv(run / ef.RESULT_FILE, index=False)
    (check,) = verify_table(run, "sac", world, "fresh")
    assert check.status == "differs" and "route 0 direction forward episode 1: success" in check.detail, check.line()


def test_collect_reads_another_profiles_committed_runs_for_an_agent_shown_beside(tmp_path, monkeypatch):
    """``"ppo@paper"`` in a seed map (notebook 06's agents shown beside): that profile's committed run, its rows
    named by the agent."""
    from vinepaper import paths

    pre = tmp_path / "pretrained"
    (pre / "paper" / "ppo-seed3").mkdir(parents=True)
    (tmp_path / "quick" / "ppo-seed0").mkdir(parents=True)
    monkeypatch.setattr(paths, "PRETRAINED", pre)
    for run, done in ((pre / "paper" / "ppo-seed3", True), (tmp_path / "quick" / "ppo-seed0", False)):
        pd.DataFrame([{"algo": "ppo", "map": "synthetic", "success": done}]).to_csv(run / "fresh.csv.gz", index=False)
    out = runtables.collect("fresh", tmp_path / "quick", {"ppo": [0], "ppo@paper": [3]}, profile="quick",
                            map_source="synthetic", compute_missing=False)
    assert out[["algo", "profile", "seed", "success"]].values.tolist() == [["ppo", "quick", 0, False],
                                                                        ["ppo@paper", "paper", 3, True]]
    with pytest.raises(FileNotFoundError, match="vinepaper fresh --algo ppo --seed 4 --profile paper"):
        runtables.collect("fresh", tmp_path / "quick", {"ppo@paper": [4]}, profile="quick", map_source="synthetic",
                          compute_missing=False)


@pytest.mark.parametrize(("lo", "hi", "holds"), [(91.0, 95.0, True), (85.0, 97.0, None), (70.0, 88.0, False)])
def test_a_share_of_at_least_90_percent_is_judged_by_its_interval(lo, hi, holds):
    finished = pd.DataFrame([{"agent": "SAC", "profile": "quick", "algo": "sac", "controller": "raw", "k_m": np.nan,
                              "kind": kind, "seeds": 3, "legs_finished_pct": 92.0 if kind == "aerial" else 80.0,
                              "ci_low": lo if kind == "aerial" else 70.0, "ci_high": hi if kind == "aerial" else 90.0}
                             for kind in ("aerial", "synthetic", "test")])
    first = benchmarkclaims.findings(finished, gen.controller_table(_benchmark_legs()))[0]
    assert first.holds is holds and first.values["95 % CI"] == f"{lo:.1f}-{hi:.1f}"
