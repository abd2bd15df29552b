"""The agent-free controllers' tables: MPPI driven with given settings, its settings chosen on validation legs by a
rule that could go either way, the same table whatever the number of cores, and the committed table used only
where it is current."""

import json
from types import SimpleNamespace

import pandas as pd
import pytest

from vinepaper.config import ConfigError
from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import controllers as ct
from vinepaper.experiments import controllertables as ctt
from vinepaper.sim import benchmark as bm

TINY = {"samples": 16, "horizon": 10}
SYNTHETIC_WORLD = SimpleNamespace(is_aerial=False, full_map=None, tests=[], map_name="synthetic", map_sha256="x")


@pytest.fixture(scope="module")
def one_scenario():
    sc = bm.load_benchmark(kinds=("synthetic",))[0]
    return [bm.BenchmarkScenario(sc.name, sc.map, sc.corners, sc.waypoints[:3], sc.straight_line_m, sc.choice,
                                 kind="synthetic")]


def test_mppi_is_driven_with_its_settings_and_refuses_unknown_ones(one_scenario):
    rows = ctt.drive("mppi", one_scenario, TINY)
    assert len(rows) == 2 and {r["controller"] for r in rows} == {"mppi"}
    assert {r["settings"] for r in rows} == {json.dumps(TINY, sort_keys=True)}
    assert all(r["inference_ms"] > 0 for r in rows)  # its compute, measured per leg
    again = ctt.drive("mppi", one_scenario, TINY)
    assert [r["n_steps"] for r in rows] == [r["n_steps"] for r in again]  # seeded: the same legs
    other = ctt.drive("mppi", one_scenario, {**TINY, "seed": 1})
    assert [r["n_steps"] for r in rows] != [r["n_steps"] for r in other] or \
        [r["path_length_m"] for r in rows] != [r["path_length_m"] for r in other]
    with pytest.raises(ConfigError, match="sampels"):
        ctt.drive("mppi", one_scenario, {"sampels": 8})
    with pytest.raises(ValueError, match="only MPPI takes settings"):
        ctt.drive("tracker", one_scenario, {"samples": 8})
    assert "_candidate" not in ct.CONTROLLERS


def _legs(settings, finished, collisions, steps):
    return [{"settings": json.dumps(settings, sort_keys=True), "finished": f, "collision_steps": c, "n_steps": n}
            for f, c, n in zip(finished, collisions, steps, strict=True)]


def test_the_choice_takes_legs_finished_then_collisions_then_steps():
    a, b, c = {}, {"samples": 64}, {"horizon": 30}
    t = pd.DataFrame(_legs(a, [1, 1, 0], [0, 0, 0], [100, 100, 1]) + _legs(b, [1, 1, 1], [9, 9, 9], [500] * 3))
    assert ct.choose(t) == b  # more legs finished beats fewer collisions
    t = pd.DataFrame(_legs(a, [1, 1], [5, 5], [100, 100]) + _legs(b, [1, 1], [1, 1], [300, 300]))
    assert ct.choose(t) == b  # equal legs: fewer collision steps
    t = pd.DataFrame(_legs(a, [1, 1], [1, 1], [300, 300]) + _legs(c, [1, 1], [1, 1], [200, 200]))
    assert ct.choose(t) == c  # then fewer steps
    t = pd.DataFrame(_legs(b, [1], [1], [200]) + _legs(c, [1], [1], [200]))
    assert ct.choose(t) == b  # then the earlier candidate


def test_round_two_changes_round_ones_choice_one_setting_at_a_time():
    a, b = {}, {"horizon": 60}
    t = pd.DataFrame(_legs(a, [1, 0], [0, 0], [100, 1]) + _legs(b, [1, 1], [3, 3], [90, 90]))
    assert ctt.round_two(t, ({"w_progress": 300.0}, {"horizon": 80}, {"horizon": 60}, {"w_progress": 300.0})) == \
        [{"horizon": 60, "w_progress": 300.0}, {"horizon": 80}]  # b is chosen; b itself and repeats are not driven
    t = pd.DataFrame(_legs(a, [1, 1], [0, 0], [100, 100]) + _legs(b, [1, 0], [3, 3], [90, 90]))
    assert ctt.round_two(t, ({"horizon": 80}, {"samples": 64})) == [{"horizon": 80}, {"samples": 64}]


def test_the_validation_table_drives_round_two_from_round_ones_choice(monkeypatch, one_scenario):
    from vinepaper.experiments import validation

    monkeypatch.setattr(validation, "scenarios_for", lambda world, **kw: one_scenario)
    driven = []
    real = ctt.drive
    monkeypatch.setattr(ctt, "drive", lambda name, scs, c, **kw: driven.append(c) or real(name, scs, c, **kw))
    cands = (TINY, {**TINY, "horizon": 5})
    table = ctt.validation_table(SYNTHETIC_WORLD, candidates=cands, second=({"samples": 8}, {"horizon": 5}),
                                log=lambda *_: None)
    first = ct.choose(table[table["settings"].isin([json.dumps(c, sort_keys=True) for c in cands])])
    assert driven[:2] == list(cands) and driven[2:] == [c for c in ({**first, "samples": 8}, {**first, "horizon": 5})
                                                        if c not in cands]
    assert list(table["settings"].unique()) == [json.dumps(c, sort_keys=True) for c in driven]


def test_the_validation_table_is_the_same_on_one_core_and_two(monkeypatch, one_scenario):
    from vinepaper.experiments import validation

    monkeypatch.setattr(validation, "scenarios_for", lambda world, **kw: one_scenario)
    cands = (TINY, {**TINY, "horizon": 5})
    one = ctt.validation_table(SYNTHETIC_WORLD, candidates=cands, second=(), cores=1, log=lambda *_: None)
    two = ctt.validation_table(SYNTHETIC_WORLD, candidates=cands, second=(), cores=2, log=lambda *_: None)
    cols = list(ct.COLUMNS)
    pd.testing.assert_frame_equal(one[cols], two[cols])
    assert list(one["settings"].unique()) == [json.dumps(c, sort_keys=True) for c in cands]
    assert set(one["bench_id"]) == {eb.bench_id()} and set(one["table"]) == {"validation"}


def test_the_committed_table_is_used_only_where_it_is_current(monkeypatch, tmp_path):
    monkeypatch.setattr(ct, "table_file", lambda name, what: tmp_path / f"{name}-{what}.csv.gz")
    calls = []

    def fake_benchmark_table(world, name, **kw):
        calls.append(name)
        return pd.DataFrame([{"controller": name, "finished": True, "map": world.map_name}])

    monkeypatch.setattr(ctt, "benchmark_table", fake_benchmark_table)
    with pytest.raises(FileNotFoundError, match="vinepaper controllers --name mppi"):
        ctt.collect(SYNTHETIC_WORLD, ["mppi"], compute_missing=False)
    assert ct.mppi_settings() == {}  # no validation table: the defaults
    from vinepaper.experiments import steps

    now = json.dumps(steps.input_hashes("controllers"), sort_keys=True)
    older = json.dumps({**steps.input_hashes("controllers"), "vinepaper/planners/mppi.py": "0" * 64})
    val = pd.DataFrame(_legs({}, [1], [3], [10]) + _legs(TINY, [1], [0], [10])).assign(scenario="v")
    val.assign(inputs=now).to_csv(tmp_path / "mppi-validation.csv.gz", index=False)
    assert ct.mppi_settings() == TINY  # chosen on the validation table
    val.assign(inputs=older).to_csv(tmp_path / "mppi-validation.csv.gz", index=False)
    assert ct.mppi_settings() == {}  # driven by other code (older defaults, say): not a choice made now
    val.assign(inputs=now).to_csv(tmp_path / "mppi-validation.csv.gz", index=False)
    committed = pd.DataFrame([{"map": "synthetic", "controller": "mppi", "settings": json.dumps(TINY, sort_keys=True),
                               "scenario": "s", "finished": False, "bench_id": eb.bench_id(), "inputs": now}])
    committed.to_csv(tmp_path / "mppi-benchmark.csv.gz", index=False)
    out = ctt.collect(SYNTHETIC_WORLD, ["mppi"])
    assert calls == [] and not out["finished"].iloc[0]  # current: read as it is
    committed.assign(inputs=older).to_csv(tmp_path / "mppi-benchmark.csv.gz", index=False)
    ctt.collect(SYNTHETIC_WORLD, ["mppi"], log=lambda *_: None)
    assert calls == ["mppi"]  # driven by other code: driven again
    calls.clear()
    committed.assign(settings="{}").to_csv(tmp_path / "mppi-benchmark.csv.gz", index=False)
    out = ctt.collect(SYNTHETIC_WORLD, ["mppi"], log=lambda *_: None)
    assert calls == ["mppi"] and out["finished"].iloc[0]  # driven with other settings: driven again
    committed.assign(map="aerial").to_csv(tmp_path / "mppi-benchmark.csv.gz", index=False)
    ctt.collect(SYNTHETIC_WORLD, ["mppi"], log=lambda *_: None)
    assert calls == ["mppi", "mppi"]  # another map


def test_unknown_controllers_and_tables_are_refused(one_scenario):
    with pytest.raises(ValueError, match="unknown controller 'mpc'.*tracker, mppi"):
        ctt.drive("mpc", one_scenario)
    with pytest.raises(ValueError, match="validation or benchmark"):
        ct.table_file("mppi", "test")


def test_the_benchmark_table_is_the_same_driven_in_parts(monkeypatch, one_scenario):
    sc = bm.load_benchmark(kinds=("synthetic",))[:3]
    monkeypatch.setattr(eb, "scenarios_for", lambda world: sc)
    one = ctt.benchmark_table(SYNTHETIC_WORLD, "tracker", cores=1, log=lambda *_: None)
    two = ctt.benchmark_table(SYNTHETIC_WORLD, "tracker", cores=2, log=lambda *_: None)
    cols = list(ct.COLUMNS)
    pd.testing.assert_frame_equal(one[cols], two[cols])
    assert list(one["scenario"].unique()) == [s.name for s in sc]
