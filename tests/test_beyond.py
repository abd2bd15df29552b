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


def test_fallback_sweep_by_hand():
    """Per run and threshold over its validation legs: legs finished, collision steps and the tracker's share; the
    threshold its benchmark legs were driven at is the chosen one; benchmark legs never enter the sweep."""
    def row(table, seed, th, finished, collisions, tracker, n_steps=100):
        return {"profile": "beyond", "algo": "sac_residual", "seed": seed, "table": table, "threshold": th,
                "finished": finished, "collision_steps": collisions, "tracker_pct": tracker, "n_steps": n_steps}

    # the tracker's share is of all the legs' steps: (60 % of 100 + 40 % of 300) / 400 = 45 %
    rows = pd.DataFrame([row("validation", 0, 0.1, True, 0, 60.0), row("validation", 0, 0.1, True, 10, 40.0, 300),
                         row("validation", 0, 0.5, True, 30, 20.0), row("validation", 0, 0.5, False, 50, 10.0),
                         row("benchmark", 0, 0.1, False, 999, 0.0),
                         row("validation", 1, 0.1, False, 4, 70.0), row("validation", 1, 0.5, True, 2, 30.0),
                         row("benchmark", 1, 0.5, True, 1, 30.0)])
    got = beyond.fallback_sweep(rows)
    assert got[["seed", "threshold"]].values.tolist() == [[0, 0.1], [0, 0.5], [1, 0.1], [1, 0.5]]
    assert got["legs_finished_pct"].tolist() == [100.0, 50.0, 0.0, 100.0]
    assert got["collision_steps_per_leg"].tolist() == [5.0, 40.0, 4.0, 2.0]
    assert got["tracker_pct"].tolist() == [45.0, 15.0, 70.0, 30.0]
    assert got["chosen"].tolist() == [True, False, False, True]
    assert set(got["method"]) == {"W-A* + tracker + SAC residual [beyond] + fallback"}
    assert beyond.fallback_sweep(rows[rows["table"] == "benchmark"]).empty


@pytest.mark.slow
def test_the_committed_fallback_tables_give_a_sweep_and_its_figure(aerial_path):
    """The committed path agents' fallback tables, collected with their validation rows, give one sweep row per run and
    candidate threshold, each run's chosen threshold the one its benchmark legs record, and the figure draws."""
    import matplotlib

    matplotlib.use("Agg")
    from tests.conftest import ROOT
    from vinepaper.analysis.plotting import plot_fallback_sweep
    from vinepaper.experiments import fallback, runtables

    root = ROOT / "pretrained" / "beyond"
    seed_map = {}
    for r in sorted(root.glob("*-seed*")):
        if (r / "fallback.csv.gz").exists():
            algo, seed = r.name.rsplit("-seed", 1)
            seed_map.setdefault(algo, []).append(int(seed))
    assert seed_map, "the beyond profile's committed path agents have fallback tables"
    said = []
    rows = runtables.collect("fallback", root, {**seed_map, "sac_path": [*seed_map.get("sac_path", []), 99]},
                             profile="beyond", map_source="aerial", compute_missing=False, skip_missing=True,
                             log=said.append)
    assert said == ["sac_path seed 99 of beyond: no fallback.csv.gz (missing), left out"]
    assert set(rows["table"]) == {"validation", "benchmark"}
    sweep = beyond.fallback_sweep(rows)
    runs = sweep[["algo", "seed"]].drop_duplicates()
    assert len(runs) == sum(len(s) for s in seed_map.values())
    assert len(sweep) == len(runs) * len(fallback.THRESHOLDS)
    assert (sweep.groupby(["algo", "seed"])["chosen"].sum() == 1).all()
    assert sweep["tracker_pct"].between(0, 100).all() and sweep["legs_finished_pct"].between(0, 100).all()
    fig = plot_fallback_sweep(sweep)
    for ax in fig.axes:  # per run a line over every threshold and a star at the chosen one
        sizes = sorted(len(line.get_xdata()) for line in ax.get_lines())
        assert sizes == [1] * len(runs) + [len(fallback.THRESHOLDS)] * len(runs)
