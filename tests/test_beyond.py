"""Every controller in one table (notebook 08): the BARN-style score, the Pareto front and the dominance verdict on
hand-computed cases, and which rows are shown."""

import numpy as np
import pandas as pd
import pytest

from vinepaper.analysis import beyond


def test_barn_score_by_hand():
    # OT = 4 m / 2 m/s = 2 s; AT = 100 steps x 0.05 = 5 s: 2 / 5; AT = 20 steps = 1 s -> clipped to OT: 1;
    # AT = 400 steps = 20 s -> clipped to 8 OT = 16 s: 2 / 16; unfinished: 0; no optimal length: 0
    got = beyond.barn_score([True, True, True, False, True], [100, 20, 400, 50, 10], [4.0, 4.0, 4.0, 4.0, np.nan])
    np.testing.assert_allclose(got, [0.4, 1.0, 0.125, 0.0, 0.0])


def _summary(rows):
    return pd.DataFrame(rows, columns=["method", "steps", "avg_impass_pct", "legs_finished_pct"])


def test_pareto_front_by_hand():
    t = _summary([["fast", 80, 30.0, 90.0], ["safe", 120, 15.0, 100.0], ["worse", 130, 20.0, 100.0],
                  ["none", np.nan, np.nan, 0.0], ["fast_but_fewer", 80, 30.0, 50.0]])
    assert beyond.pareto_front(t).tolist() == [True, True, False, False, False]
    # equal on every count: neither dominates the other
    assert beyond.pareto_front(_summary([["a", 100, 10.0, 100.0], ["b", 100, 10.0, 100.0]])).tolist() == [True, True]


def _legs(method_rows):
    rows = []
    for controller, algo, k, seed, finished, steps, impass in method_rows:
        rows.append({"controller": controller, "algo": algo, "profile": "quick", "k_m": k, "seed": seed,
                     "kind": "aerial", "scenario": "s", "leg": 0, "finished": finished, "n_steps": steps,
                     "avg_impassability_pct": impass, "max_impassability_pct": 2 * impass, "collision_steps": 1,
                     "plan_ms": 1.0, "inference_ms": steps * 0.5})
    return pd.DataFrame(rows)


def test_select_keeps_raw_the_chosen_k_and_the_controllers():
    nan = float("nan")
    legs = _legs([("raw", "sac", nan, 0, True, 100, 10.0), ("hybrid", "sac", 1.0, 0, True, 90, 8.0),
                  ("hybrid", "sac", 2.0, 0, True, 80, 9.0), ("mppi", "mppi", nan, 0, True, 120, 5.0)])
    chosen = pd.DataFrame({"profile": ["quick"], "algo": ["sac"], "k_m": [1.0]})
    shown = beyond.select(legs, chosen)
    assert shown["method"].tolist() == ["SAC", "SAC + W-A* (k = 1 m)", "W-A* + MPPI"]
    assert beyond.select(legs, None)["method"].tolist() == ["SAC", "W-A* + MPPI"]  # no choice: no hybrid shown


def test_per_seed_and_summary_with_intervals_and_the_dominance_verdict():
    nan = float("nan")
    rows = []
    for seed in range(4):  # "a": fewer steps, less impassability, as many legs as "b" in every seed
        rows += [("raw", "sac", nan, seed, True, 60 + seed, 5.0 + seed / 10), ("mppi", "mppi", nan, seed, True, 100,
                                                                            9.0)]
    planners = pd.DataFrame({"scenario": ["s"], "leg": [0], "planner": ["weighted_astar"], "path_length_m": [4.0]})
    legs = beyond.with_optimal(beyond.select(_legs(rows), None), planners)
    seeds = beyond.per_seed(legs)
    assert len(seeds) == 8 and set(seeds["legs_finished_pct"]) == {100.0}
    sac0 = seeds[(seeds["method"] == "SAC") & (seeds["seed"] == 0)].iloc[0]
    assert sac0["ms_per_step"] == pytest.approx((1.0 + 30.0) / 60) and sac0["barn_score"] == pytest.approx(2 / 3)
    s = beyond.summary(seeds, legs, reps=200)
    sac = s[s["method"] == "SAC"].iloc[0]
    assert sac["steps"] == 61.5 and sac["steps_ci_low"] >= 60 and sac["steps_ci_high"] <= 63
    assert s.set_index("method")["pareto"].to_dict() == {"SAC": True, "W-A* + MPPI": False}
    assert beyond.dominates(s, "SAC", "W-A* + MPPI", "aerial") is True
    assert beyond.dominates(s, "W-A* + MPPI", "SAC", "aerial") is False
    assert beyond.dominates(s, "SAC", "nobody", "aerial") is None
    # two seeds give no interval: cannot judge
    assert (s["legs_finished_pct_ci_low"] == 100.0).all()  # every leg finished in every resample
    with pytest.raises(ValueError, match="with_optimal"):
        beyond.summary(seeds, legs.drop(columns=["optimal_m"]))


def test_a_controller_with_one_run_gets_an_interval_over_scenarios():
    nan = float("nan")
    legs = _legs([("mppi", "mppi", nan, 0, f, n, x) for f, n, x in
                  [(True, 100, 5.0), (True, 140, 9.0), (False, 1000, 30.0), (True, 120, 7.0)]])
    legs["scenario"] = ["a", "b", "c", "d"]
    planners = pd.DataFrame({"scenario": list("abcd"), "leg": [0] * 4, "planner": ["weighted_astar"] * 4,
                             "path_length_m": [4.0] * 4})
    legs = beyond.with_optimal(beyond.select(legs, None), planners)
    s = beyond.summary(beyond.per_seed(legs), legs, reps=500).iloc[0]
    assert s["seeds"] == 1 and s["legs_finished_pct"] == 75.0 and s["steps"] == 120.0
    assert s["legs_finished_pct_ci_low"] < 75.0 < s["legs_finished_pct_ci_high"] <= 100.0
    assert 100.0 <= s["steps_ci_low"] <= 120.0 <= s["steps_ci_high"] <= 140.0  # medians of finished legs only
    again = beyond.summary(beyond.per_seed(legs), legs, reps=500).iloc[0]
    assert again["steps_ci_low"] == s["steps_ci_low"]  # seeded
