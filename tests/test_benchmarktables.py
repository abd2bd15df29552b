"""The benchmark's summary tables: the planners per scenario and the legs finished per agent and controller, on
hand-made rows."""

import pandas as pd

from vinepaper.analysis.benchmarktables import legs_finished_summary, planners_per_scenario


def test_the_planners_are_summed_per_scenario_in_the_order_met():
    rows = [{"kind": "synthetic", "scenario": "s1", "planner": "weighted_astar", "leg": i, "path_length_m": 1.0 + i,
             "avg_impassability_pct": 10.0 * i, "max_impassability_pct": 20.0 + i, "plan_ms": 0.5}
            for i in range(3)]
    rows.append({"kind": "aerial", "scenario": "a1", "planner": "straight_line", "leg": 0, "path_length_m": 2.004,
                 "avg_impassability_pct": 1.0, "max_impassability_pct": 3.0, "plan_ms": 0.001})
    t = planners_per_scenario(rows)
    assert list(t["scenario"]) == ["s1", "a1"]  # not sorted: the benchmark's order
    s1 = t.iloc[0]
    assert (s1["legs"], s1["path_length_m"], s1["avg_impassability_pct"], s1["max_impassability_pct"],
            s1["plan_ms"]) == (3, 6.0, 10.0, 22.0, 1.5)
    assert t.iloc[1]["path_length_m"] == 2.0 and t.iloc[1]["plan_ms"] == 0.0  # rounded to 0.01


def test_legs_finished_has_a_column_per_kind_driven_in_the_sets_order_and_the_controllers_last():
    finished = pd.DataFrame([
        {"agent": "SAC", "controller": "raw", "kind": k, "legs_finished_pct": p, "ci_low": p - 5, "ci_high": p + 1}
        for k, p in (("mine", 50.0), ("aerial", 90.0))] + [
        {"agent": "SAC", "controller": "hybrid", "kind": "aerial", "legs_finished_pct": 99.0, "ci_low": 98.0,
         "ci_high": 100.0}])
    free = pd.DataFrame({"controller": ["tracker"] * 3, "kind": ["aerial", "aerial", "mine"],
                         "finished": [True, False, True]})
    t = legs_finished_summary(finished, free, ["aerial", "synthetic", "mine"], label=lambda c: f"W-A* + {c}")
    assert list(t.columns) == ["agent", "aerial", "mine"]  # a registered kind is a column; one not driven is not
    assert t.iloc[0].tolist() == ["SAC", "90.0 [85.0-91.0]", "50.0 [45.0-51.0]"]  # the raw rows only
    assert t.iloc[1].tolist() == ["W-A* + tracker", "50.0", "100.0"]
