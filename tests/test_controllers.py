"""The agent-free controllers' tables: MPPI driven with given settings, its settings chosen on validation legs by a
rule that could go either way, the same table whatever the number of cores, and the committed table used only
where it is current."""

import json
from types import SimpleNamespace

import numpy as np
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


def _driven(starts, chains, max_steps=400, size=80):
    """Each controller of ``starts`` following the straight line of its chain on a free grid, all at once through
    the episode loop; the drives and the number of steps each controller computed."""
    from vinepaper.experiments import evaluation
    from vinepaper.planners.following import Following
    from vinepaper.sim.terrain import MapStack

    grid = np.zeros((size, size))
    paths = [np.linspace(c[0], c[1], 50) for c in chains]
    calls = [0] * len(starts)

    def start(path_m, g, params):  # robot i's own controller, counting the steps it computes
        i = next(k for k, p in enumerate(paths) if p is path_m)
        step = starts[i](path_m, g, params)

        def counted(state):
            calls[i] += 1
            return step(state)
        return counted

    policy = Following(paths, [grid] * len(paths), start)
    runs = evaluation.drive(policy, MapStack([grid]), [0] * len(chains), [np.asarray(c) for c in chains],
                            max_steps=max_steps, reset_state=False)
    return runs, calls, policy


def test_a_controller_drives_through_the_episode_loop_and_its_legs_end_by_the_agents_rules():
    """The tracker reaches its goal (within the MDP's acceptance radius); a controller that stands still runs to
    the step limit; one that drives straight ahead, away from its goal, leaves the map. A robot that has ended is
    not computed any more, and each robot's controller time is measured."""
    from vinepaper.experiments import controllers

    tracker = controllers.CONTROLLERS["tracker"].start

    def still(path_m, grid, params):
        return lambda state: np.zeros(4)

    def ahead(path_m, grid, params):
        return lambda state: np.full(4, 8.0)

    chains = [np.array([[2.0, 2.0], [2.0, 6.0]]), np.array([[4.0, 2.0], [4.0, 3.0]]),
              np.array([[6.0, 2.0], [7.5, 2.0]])]
    runs, calls, policy = _driven([tracker, still, ahead], chains, max_steps=400)
    assert [r.end_reason for r in runs] == ["goal", "step_limit", "off_map"]
    assert np.hypot(*(runs[0].states[-1, :2] - chains[0][1])) < 0.3
    assert len(runs[1].states) == 401
    assert calls == [len(r.actions) for r in runs]  # each computed only while it drove
    assert calls[0] < 400 and calls[2] < 400 and (policy.seconds > 0).all()


def test_a_controllers_leg_is_the_same_alone_and_beside_others():
    """MPPI (its own noise per robot) drives a leg the same whether it drives alone or beside other legs."""
    from vinepaper.experiments import controllers
    from vinepaper.planners.mppi import MPPIParams

    def mppi(path_m, grid, params):
        return controllers.start_mppi(path_m, grid, params, settings=MPPIParams(samples=32, horizon=15))

    chains = [np.array([[2.0, 2.0], [3.5, 4.0]]), np.array([[5.0, 2.0], [5.0, 3.0]])]
    together, _, _ = _driven([mppi, mppi], chains, max_steps=120)
    (alone,), _, _ = _driven([mppi], chains[:1], max_steps=120)
    np.testing.assert_array_equal(alone.states, together[0].states)
    assert alone.end_reason == together[0].end_reason



def test_a_leg_weighted_astar_cannot_plan_is_not_driven_and_keeps_its_place(monkeypatch):
    """An agent-free controller drives every leg weighted A* plans, all at once; a leg it cannot plan is
    ``no_plan``, unfinished and untimed, in its place among the others."""
    from vinepaper.experiments import benchmark as eb
    from vinepaper.sim import benchmark as bm

    scs = bm.load_benchmark(kinds=("synthetic",))[:1]
    legs = list(eb._legs(scs))
    real = eb.plan_leg
    monkeypatch.setattr(eb, "plan_leg", lambda grid, a, b: (None, 0.0) if tuple(a) == tuple(legs[1][3])
                        else real(grid, a, b))
    runs = eb.run_legs(None, scs, "tracker")
    assert [(r.scenario, r.leg) for r in runs] == [(sc.name, k) for _, sc, k, _, _ in legs]
    assert runs[1].end_reason == "no_plan" and not runs[1].finished and runs[1].control_ms == 0
    assert all(r.end_reason != "no_plan" and r.control_ms > 0 for i, r in enumerate(runs) if i != 1)
