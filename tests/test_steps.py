"""Whether a result is current is decided by content: the sha256 of every file its step read, as the result
records them, against the files now (vinepaper.experiments.steps); a touch changes nothing, an edit names the file."""

import json
import os
import shutil
import time

import pandas as pd
import pytest

from vinepaper import paths
from vinepaper.experiments import currency, steps
from vinepaper.sim.terrain import AERIAL_MAP_SHA256

RUN = paths.PRETRAINED / "quick" / "ppo-seed0"


@pytest.fixture()
def code(tmp_path):
    """A copy of the package and the data files, to edit."""
    shutil.copytree(paths.PACKAGE, tmp_path / "vinepaper", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(paths.DATA, tmp_path / "data", ignore=shutil.ignore_patterns("*.jpg"))
    return tmp_path


def test_every_listed_file_exists_and_the_hashes_are_those_of_the_content(code):
    for name in steps.STEPS:
        files = steps.input_files(name)
        assert files and all(p.is_file() for p in files.values()), name
        assert {"vinepaper/sim/mdp.py", "vinepaper/sim/metrics.py", "data/scenarios.json"} <= set(files)
    a = steps.input_hashes("evaluate", RUN / paths.POLICY_FILE, code_root=code / "vinepaper", data_root=code / "data")
    assert a == steps.input_hashes("evaluate", RUN / paths.POLICY_FILE)  # a copy hashes like the original
    assert set(a) == set(steps.input_files("evaluate")) | {"policy"}


def test_a_touch_changes_nothing_and_an_edit_names_exactly_the_file(code):
    kw = {"code_root": code / "vinepaper", "data_root": code / "data"}
    before = steps.input_hashes("benchmark", **kw)
    recorded = {"inputs": before, "map": "aerial", "map_sha256": "x"}
    later = time.time() + 10
    for f in code.rglob("*"):
        os.utime(f, (later, later))
    assert steps.out_of_date(recorded, steps.input_hashes("benchmark", **kw), map_name="aerial",
                             map_sha256="x") is None
    target = code / "vinepaper" / "planners" / "astar.py"
    target.write_text(target.read_text() + "\n# a comment is not code\n")
    assert steps.out_of_date(recorded, steps.input_hashes("benchmark", **kw)) is None
    target.write_text(target.read_text() + "_AN_EDIT = 1\n")
    reason = steps.out_of_date(recorded, steps.input_hashes("benchmark", **kw))
    assert reason == "vinepaper/planners/astar.py changed since it was computed"
    # perturb reads perturbed.py, which the benchmark's record does not hold: out of date, so named
    assert steps.out_of_date(recorded, steps.input_hashes("perturb", **kw)) == \
        "vinepaper/experiments/perturbed.py changed since it was computed"
    # a file the record holds that the step no longer reads does not matter
    assert steps.out_of_date({**recorded, "inputs": {**before, "vinepaper/old.py": "0" * 64}},
                             steps.input_hashes("benchmark", code_root=code / "vinepaper", data_root=code / "data")
                             | {"vinepaper/planners/astar.py": before["vinepaper/planners/astar.py"]}) is None
    assert "aerial map, not the synthetic one" in steps.out_of_date(recorded, before, map_name="synthetic")
    assert steps.out_of_date(recorded, before, map_sha256="y") == "its map's content differs"
    assert steps.out_of_date({"commit": "abc"}, before) == "it records no input hashes"
    assert steps.out_of_date(None, before) == "it records no provenance"
    with pytest.raises(ValueError, match="unknown pipeline step 'train'.*evaluate"):
        steps.input_files("train")
    target.unlink()
    with pytest.raises(FileNotFoundError, match="reads vinepaper/planners/astar.py, which is missing"):
        steps.input_hashes("benchmark", **kw)


def _stamped_run(tmp_path):
    """A copy of a committed run whose evaluation and leg table record the current files' hashes."""
    run = tmp_path / "quick" / RUN.name  # a run directory of profile quick: its tables' settings are quick's
    shutil.copytree(RUN, run)
    ev = json.loads((run / "evaluation.json").read_text())
    ev["provenance"]["inputs"] = steps.input_hashes("evaluate", run / paths.POLICY_FILE)
    (run / "evaluation.json").write_text(json.dumps(ev))
    legs = pd.read_csv(run / "benchmark.csv.gz", float_precision="round_trip")
    legs["inputs"] = json.dumps(steps.input_hashes("benchmark", run / paths.POLICY_FILE), sort_keys=True)
    legs.to_csv(run / "benchmark.csv.gz", index=False)
    stamp = {"map": "aerial", "map_sha256": AERIAL_MAP_SHA256}
    rows = {"perturb": {"scenario": ["1"], "success": [True], "k": [32], "perturb_seed": [0]},  # quick's settings
            "validate": {"scenario": [f"v{i}" for i in range(16)] + ["v0"] * 5, "kind": ["synthetic"] * 21,
                         "controller": ["raw"] * 16 + ["hybrid"] * 5, "k_m": [float("nan")] * 16 + [1, 2, 3, 4, 5]},
            "fresh": {"segment": ["A"] * 8, "episode": list(range(8)), "max_steps": [1000] * 8}}
    for step, cols in rows.items():
        pd.DataFrame(cols).assign(**stamp, inputs=json.dumps(steps.input_hashes(step, run / paths.POLICY_FILE),
                                                             sort_keys=True)).to_csv(run / steps.TABLES[step],
                                                                                     index=False)
    return run


def test_a_committed_run_is_current_until_its_policy_or_a_module_changes(tmp_path, code):

    run = _stamped_run(tmp_path)
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)
    assert state == {"evaluate": None, "benchmark": None, "perturb": None, "validate": None, "fresh": None,
                     "crops": state["crops"], "fallback": "no fallback.csv.gz"}  # a path agent's table alone
    assert state["crops"] in (None, "no crops.csv.gz")
    edited = code / "vinepaper" / "sim" / "validation.py"  # the validation scenarios: that table alone
    edited.write_text(edited.read_text() + "\n_AN_EDIT = 1\n")
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256,
                                         code_root=code / "vinepaper")
    assert "vinepaper/sim/validation.py" in state["validate"]
    assert state["evaluate"] is None and state["benchmark"] is None and state["perturb"] is None
    edited = code / "vinepaper" / "experiments" / "benchmark.py"
    edited.write_text(edited.read_text() + "\n_AN_EDIT = 1\n")
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256,
                                         code_root=code / "vinepaper")
    assert state["evaluate"] is None and state["perturb"] is None
    assert "vinepaper/experiments/benchmark.py" in state["benchmark"]
    assert "vinepaper/experiments/benchmark.py" in state["validate"]  # it drives the benchmark's leg protocol
    edited = code / "vinepaper" / "experiments" / "perturbed.py"
    edited.write_text(edited.read_text() + "\n_AN_EDIT = 1\n")
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256,
                                         code_root=code / "vinepaper")
    assert state["evaluate"] is None and "vinepaper/experiments/perturbed.py" in state["perturb"]
    policy = run / paths.POLICY_FILE
    policy.write_bytes(policy.read_bytes() + b"\0")
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)
    assert {k: v for k, v in state.items() if k not in ("crops", "fallback")} == {
        name: "policy changed since it was computed" for name in ("evaluate", "benchmark", "perturb", "validate",
                                                                  "fresh")}
    assert currency.committed_result_state(run, map_name="synthetic", map_sha256=None)["evaluate"].startswith(
        "it was computed on the aerial map")
    (run / "evaluation.json").unlink()
    (run / "perturbed.csv.gz").unlink()
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=None)
    assert state["evaluate"] == "no evaluation.json" and state["perturb"] == "no perturbed.csv.gz"


def test_the_hybrids_spacings_are_a_profiles_setting_read_back_from_each_leg_table():
    """The hybrid's waypoint spacings (the benchmark's and the validation legs' k sweep) are a profile's setting
    (smoke: one spacing, for speed): read back from a table's hybrid rows, part of its benchmark id, and a table
    driven with others than its profile's is out of date, the reason naming both."""
    import dataclasses

    import numpy as np

    from vinepaper.config import ConfigError
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import runtables
    from vinepaper.profiles import load_profile

    t = pd.DataFrame({"controller": ["raw", "hybrid", "hybrid"], "k_m": [np.nan, 4.0, 2.0], "map": ["synthetic"] * 3})
    spec = runtables.get("benchmark")
    assert spec.settings_of(t) == {"k_sweep": (2.0, 4.0)}
    assert runtables.get("validate").settings_of(t.assign(kind="aerial", scenario="a")) == {"n_synthetic": 0,
                                                                                           "k_sweep": (2.0, 4.0)}
    assert spec.settings_for(load_profile("smoke")) == {"k_sweep": (2.0,)}
    assert spec.settings_for(load_profile("quick")) == {"k_sweep": eb.K_SWEEP}
    assert eb.bench_id((2.0, 4.0)) != eb.bench_id() == eb.bench_id(eb.K_SWEEP)
    assert spec.stale_reason(t.assign(bench_id=eb.bench_id((2.0, 4.0))), "synthetic") == ""
    assert spec.stale_reason(t.assign(bench_id=eb.bench_id()), "synthetic") == "from another benchmark or protocol"
    assert currency.settings_differ("benchmark", t, "quick") == ("it was driven with k_sweep = (2.0, 4.0) where its "
                                                              "profile now asks for (1.0, 2.0, 3.0, 4.0, 5.0)")
    assert currency.settings_differ("benchmark", t.assign(k_m=[np.nan, 2.0, 2.0]), "smoke") is None
    with pytest.raises(ConfigError, match="k_sweep must be a list of waypoint spacings"):
        dataclasses.replace(load_profile("smoke"), k_sweep=[0.0])


def test_a_table_driven_with_other_settings_than_its_profiles_is_out_of_date(tmp_path):
    """A profile's settings (the perturbed rollouts per scenario, the validation vineyards, the episode limit) are
    read back from each table: a table made with others is re-derived, and the reason names both values."""
    run = _stamped_run(tmp_path)
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)
    assert state["perturb"] is None and state["validate"] is None and state["fresh"] is None
    t = pd.read_csv(run / "perturbed.csv.gz")
    t.assign(k=4).to_csv(run / "perturbed.csv.gz", index=False)
    t = pd.read_csv(run / "fresh.csv.gz")
    t.assign(max_steps=200).to_csv(run / "fresh.csv.gz", index=False)
    t = pd.read_csv(run / "validation.csv.gz")
    t.iloc[:2].to_csv(run / "validation.csv.gz", index=False)
    state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)
    assert state["perturb"] == "it was driven with k = 4 where its profile now asks for 32"
    assert state["fresh"] == "it was driven with max_steps = 200 where its profile now asks for 1000"
    assert state["validate"] == "it was driven with n_synthetic = 2 where its profile now asks for 16"
    assert state["evaluate"] is None and state["benchmark"] is None
    t = pd.read_csv(run / "fresh.csv.gz")
    t.drop(columns="episode").to_csv(run / "fresh.csv.gz", index=False)  # stamped, but its settings are gone
    assert "its settings cannot be read" in currency.committed_result_state(
        run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)["fresh"]


def test_every_step_that_drives_legs_reads_the_episode_loop_it_drives_them_with():
    """The benchmark's leg loop is the evaluation's episode loop (``experiments.benchmark.drive`` calls
    ``experiments.evaluation.drive``): an edit to it makes every leg table out of date, not only the evaluations."""
    import ast

    src = (paths.PACKAGE / "experiments" / "benchmark.py").read_text()
    imported = {f"experiments/{a.name}.py" for node in ast.parse(src).body  # the module's own imports
                if isinstance(node, ast.ImportFrom) and node.module == "vinepaper.experiments" for a in node.names}
    assert "experiments/evaluation.py" in imported
    for name, st in steps.STEPS.items():
        if "experiments/benchmark.py" in st.code:
            assert imported <= set(st.code), (name, imported - set(st.code))


def test_every_committed_result_records_its_inputs():
    """What the pipeline needs to install a committed result instead of computing it again."""
    for ev in sorted(paths.PRETRAINED.glob("*/*/evaluation.json")):
        prov = json.loads(ev.read_text())["provenance"]
        assert set(prov["inputs"]) >= set(steps.input_files("evaluate")) | {"policy"}, ev
        assert prov["inputs"]["policy"] == prov["policy_sha256"], ev
    for legs in sorted(paths.PRETRAINED.glob("*/*/benchmark.csv.gz")):
        rec = steps.recorded_inputs_of_legs(pd.read_csv(legs, usecols=["inputs", "map", "map_sha256"]))
        assert rec is not None and set(rec["inputs"]) >= set(steps.input_files("benchmark")) | {"policy"}, legs


def test_a_module_is_hashed_by_its_code_not_its_comments_docstrings_or_layout():
    base = steps.code_digest('"""Module."""\nimport os\n\n\ndef f(x):\n    """Doc."""\n    return x + 1\n')
    assert steps.code_digest("import os\ndef f(x):\n    return x+1  # why\n") == base
    assert steps.code_digest("import os\ndef f(x):\n    return x + 2\n") != base
    assert steps.code_digest("import os\ndef f(x):\n    'a string that is code, not a docstring'\n"
                             "    return x + 1\n") == base  # a leading string literal is a docstring
    assert steps.code_digest("import os\ndef f(x):\n    y = 'kept'\n    return x + 1\n") != base
    assert steps.content_digest(b'{"a": 1}', "data/x.json") != steps.content_digest(b'{"a":1}', "data/x.json")


@pytest.mark.parametrize("profile", ["quick", "general", "paper"])
def test_the_committed_results_of_the_pipeline_profiles_are_current_with_this_code(profile):
    """What the pipeline installs on a fresh clone instead of computing: every committed result of the profiles it
    runs records the digests of the files in front of you. A change to the dynamics, the MDP, the metrics or a
    protocol module fails here until `vinepaper verify --profile P --all --restamp` has re-derived and stamped
    them (or `--update` has written them again)."""
    stale = {}
    for run in sorted((paths.PRETRAINED / profile).glob("*-seed*")):
        if not (run / paths.POLICY_FILE).exists() or not (run / "evaluation.json").exists():
            continue
        state = currency.committed_result_state(run, map_name="aerial", map_sha256=AERIAL_MAP_SHA256)
        why = {k: v for k, v in state.items() if v and not v.startswith("no ")}  # a table not made is no staleness
        if why:
            stale[run.name] = why
    assert stale == {}, f"{len(stale)} committed runs of {profile} are out of date: {next(iter(stale.items()))}"


def test_the_committed_controller_tables_are_current_with_this_code():
    """MPPI's committed validation and benchmark tables (``vinepaper controllers``) record the inputs of the
    controllers step as they are now, this benchmark, and the benchmark table the settings its validation table
    chooses: otherwise notebooks 07 and 08 would show legs another MPPI drove."""
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import controllers

    now = steps.input_hashes("controllers")
    tables = {what: controllers.table_file("mppi", what) for what in ("validation", "benchmark")}
    assert all(f.exists() for f in tables.values()), "drive them: vinepaper controllers --name mppi"
    for f in tables.values():
        t = pd.read_csv(f, dtype={"scenario": str})
        recorded = json.loads(t["inputs"].iloc[0])
        changed = sorted(k for k in set(now) | set(recorded) if now.get(k) != recorded.get(k))
        assert changed == [], f"{f.name}: out of date with {changed}; drive it again: vinepaper controllers"
        assert set(t["bench_id"]) == {eb.bench_id()} and set(t["map"]) == {"aerial"}, f.name
    bench = pd.read_csv(tables["benchmark"], dtype={"scenario": str})
    assert set(bench["settings"]) == {json.dumps(controllers.mppi_settings(), sort_keys=True)}


def test_the_committed_controller_benchmark_covers_every_leg(aerial_path):
    """MPPI's committed benchmark table has a row for every benchmark leg (the legs are cut from the aerial map)."""
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import controllers

    bench = pd.read_csv(controllers.table_file("mppi", "benchmark"), dtype={"scenario": str})
    assert len(bench) == sum(sc.n_legs for sc in eb.scenarios_for(_aerial_world()))


def _aerial_world():
    from vinepaper.sim.world import World

    return World("aerial")


def test_a_path_conditioned_agents_results_read_its_paths_modules_and_no_other_agents_do(tmp_path):
    """A path-conditioned agent's policy plans weighted A*'s path and takes the tracker's step
    (agents.pathfollow.PathPolicy): those modules are inputs of its results, and of no other agent's."""
    for algo, extra in (("sac_residual", True), ("sac", False)):
        run = tmp_path / "quick" / f"{algo}-seed0"
        run.mkdir(parents=True)
        (run / paths.POLICY_FILE).write_bytes(b"weights")
        for name in ("evaluate", "benchmark", "validate"):
            got = set(steps.input_hashes(name, run / paths.POLICY_FILE))
            assert ({"vinepaper/agents/pathfollow.py", "vinepaper/planners/tracking.py"} <= got) is extra, (algo, name)
            assert got - {"policy"} >= set(steps.input_files(name))
