"""Statistics against values worked out by hand."""

import numpy as np
import pytest

from vinepaper.analysis import stats


def test_median_and_quartiles_by_hand():
    # sorted 1 2 3 4: median 2.5; q25 at position 0.75 -> 1.75; q75 at 2.25 -> 3.25
    assert stats.median_iqr([4, 1, 3, 2]) == (2.5, 1.75, 3.25)
    assert stats.median_iqr([7.0]) == (7.0, 7.0, 7.0)
    assert np.isnan(stats.median_iqr([np.nan])[0])


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 values: drop the lowest two and highest two -> mean(3, 4, 5, 6) = 4.5, whatever the outliers are
    assert stats.iqm(np.array([[1], [2], [3], [4], [5], [6], [7], [1000]])) == pytest.approx(4.5)
    assert stats.iqm(np.array([[-1e6, 3], [4, 5], [6, 1e6]])) == pytest.approx(4.5)


def test_probability_of_improvement_by_hand():
    x = np.array([[1.0], [2.0]])  # lower is better: x beats y in every pairing
    y = np.array([[3.0], [4.0]])
    assert stats.probability_of_improvement(x, y) == 1.0
    assert stats.probability_of_improvement(y, x) == 0.0
    assert stats.probability_of_improvement(x, y, lower_is_better=False) == 0.0
    # pairs (1,1) tie -> 1/2, (1,3) win, (2,1) loss, (2,3) win: (0.5 + 1 + 0 + 1) / 4 = 0.625
    assert stats.probability_of_improvement([[1.0], [2.0]], [[1.0], [3.0]]) == pytest.approx(0.625)
    # averaged over tasks: task 0 gives 1, task 1 gives 0
    assert stats.probability_of_improvement([[1.0, 9.0]], [[2.0, 8.0]]) == pytest.approx(0.5)


def test_bootstrap_intervals_bracket_the_point_and_are_seeded():
    rng = np.random.default_rng(0)
    scores = {"a": rng.normal(10, 1, (5, 2)), "b": rng.normal(12, 1, (5, 2))}
    out = stats.iqm_with_ci(scores, reps=300, seed=1)
    for k, (p, lo, hi) in out.items():
        assert lo <= p <= hi
        assert p == pytest.approx(stats.iqm(scores[k]))
    assert out == stats.iqm_with_ci(scores, reps=300, seed=1)
    rows = stats.improvement_matrix(scores, reps=300, seed=1)
    ab = next(r for r in rows if (r["x"], r["y"]) == ("a", "b"))
    ba = next(r for r in rows if (r["x"], r["y"]) == ("b", "a"))
    assert ab["p"] == pytest.approx(stats.probability_of_improvement(scores["a"], scores["b"]))
    assert ab["p"] + ba["p"] == pytest.approx(1.0)
    assert ab["lo"] <= ab["p"] <= ab["hi"]


def test_bad_scores_are_named():
    with pytest.raises(ValueError, match="num_runs, num_tasks"):
        stats.iqm_with_ci({"sac": np.zeros(3)})
    with pytest.raises(ValueError, match="non-finite"):
        stats.iqm_with_ci({"sac": np.array([[1.0, np.nan]])})


def test_wilson_interval_matches_hand_computed_values():
    from vinepaper.analysis.stats import wilson_interval

    # z = 1.959964: 9/10 -> centre (0.9 + z^2/20) / (1 + z^2/10), half z*sqrt(0.09/10 + z^2/400) / (1 + z^2/10)
    lo, hi = wilson_interval(9, 10)
    assert round(lo, 4) == 0.5958 and round(hi, 4) == 0.9821
    assert wilson_interval(0, 3) == (0.0, pytest.approx(0.56150, abs=1e-5))
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and round(lo, 4) == 0.7225
    assert np.isnan(wilson_interval(0, 0)[0])
    with pytest.raises(ValueError, match="not a count"):
        wilson_interval(4, 3)


def test_table1_opens_each_scenario_with_completion_over_every_seed():
    import pandas as pd

    from vinepaper.analysis import results

    df = pd.DataFrame({"algo": ["sac"] * 4 + ["ppo"] * 2, "scenario": ["1"] * 6,
                       "success": [True, True, False, True, True, False], "collision_steps": [0, 3, 9, 0, 0, 0],
                       "path_length_m": [20.0, 21, 5, 22, 24, 3], "avg_impassability_pct": [10.0, 11, 50, 12, 9, 40],
                       "max_impassability_pct": [50.0, 60, 90, 55, 45, 80]})
    t1 = results.table1(df, {}, ["sac", "ppo"])
    shown = results.table1_display(t1, ["sac", "ppo"], df=df)
    assert list(shown["metric"][:2]) == ["finished (all seeds)", "finished, no collision"]
    assert shown.iloc[0]["SAC"] == "3/4 [30-95 %]" and shown.iloc[1]["SAC"] == "2/4 [15-85 %]"
    assert shown.iloc[0]["PPO"].startswith("1/2 ") and shown.iloc[1]["PPO"].startswith("1/2 ")
    assert shown.iloc[2]["SAC"].startswith("21.00 [20.50-21.50] (3/4 finished)")  # medians over finished seeds


@pytest.mark.slow
def test_poi_with_ci_is_rliables_statistic_and_its_interval_agrees_with_rliables_bootstrap():
    from rliable import library, metrics

    from vinepaper.analysis.stats import poi_with_ci, probability_of_improvement

    # by hand: lower is better; x = [1, 2] both beat y = [3]; a tie counts one half
    assert poi_with_ci(np.array([[1.0], [2.0]]), np.array([[3.0]]))[0] == 1.0
    assert poi_with_ci(np.array([[1.0], [3.0]]), np.array([[3.0]]))[0] == 0.75
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.integers(0, 4, size=(10, 2)).astype(float)  # ties on purpose
        y = rng.integers(0, 4, size=(7, 2)).astype(float)
        assert poi_with_ci(x, y, reps=10)[0] == pytest.approx(probability_of_improvement(x, y), abs=1e-12)
    x, y = rng.normal(size=(10, 2)), rng.normal(size=(10, 2)) + 0.5
    p, lo, hi = poi_with_ci(x, y, reps=4000, seed=0)
    np.random.seed(0)  # noqa: NPY002 (rliable's generator)
    _, ci = library.get_interval_estimates({"xy": (-x, -y)}, metrics.probability_of_improvement, reps=4000)
    assert lo == pytest.approx(float(ci["xy"][0, 0]), abs=0.03) and hi == pytest.approx(float(ci["xy"][1, 0]), abs=0.03)
    assert lo <= p <= hi
    assert poi_with_ci(x, y, reps=500, seed=3) == poi_with_ci(x, y, reps=500, seed=3)  # one seed, one answer


def test_the_perturbed_protocol_statistics_by_hand():
    import pandas as pd

    from vinepaper.analysis import perturbed

    # two seeds, four rollouts each on one scenario: seed 0 finishes 3 (one without collision), seed 1 none
    rows = pd.DataFrame({
        "algo": ["sac"] * 8, "seed": [0] * 4 + [1] * 4, "scenario": ["1"] * 8,
        "success": [True, True, True, False, False, False, False, False],
        "collision_steps": [0, 2, 4, 9, 1, 1, 1, 1],
        "path_length_m": [20.0, 22.0, 24.0, 5.0, 1, 1, 1, 1],
        "avg_impassability_pct": [10.0, 20.0, 30.0, 0, 0, 0, 0, 0],
        "max_impassability_pct": [50.0, 60.0, 70.0, 0, 0, 0, 0, 0],
        "n_steps": [400, 500, 600, 2000, 2000, 2000, 2000, 2000],
    })
    seeds = perturbed.per_seed(rows)
    s0, s1 = seeds.iloc[0], seeds.iloc[1]
    assert (s0["finished"], s0["finished_rate"], s0["finished_no_collision_rate"]) == (3, 0.75, 0.25)
    assert s0["path_length_m_mean"] == 22.0 and s0["n_steps_sd"] == pytest.approx(np.std([400, 500, 600]))
    assert s0["collision_steps_mean"] == 15 / 4
    assert s1["finished_rate"] == 0 and np.isnan(s1["path_length_m_mean"])
    nominal = pd.DataFrame({"algo": ["sac", "sac"], "seed": [0, 1], "scenario": ["1", "1"], "success": [True, False]})
    t = perturbed.over_seeds(seeds, nominal, reps=500)
    r = t.iloc[0]
    assert r["finished_pct"] == pytest.approx(37.5) and r["finished_lo"] == 0 and r["finished_hi"] == 75
    assert r["path_length_m_median"] == 22.0 and r["seeds_with_a_finish"] == 1  # the seed with no finish has none
    assert r["nominal_finished"] == "1/2" and r["n_steps_within_seed_sd"] == pytest.approx(np.std([400, 500, 600]))
    shown = perturbed.display_table(t)
    assert shown.iloc[0]["finished (of 4 per seed)"] == "38 % [0-75]" and "(1/2 seeds)" in shown.iloc[0]["path (m)"]
    m, lo, hi = perturbed.mean_with_ci([1.0, 1.0, 1.0])
    assert (m, lo, hi) == (1.0, 1.0, 1.0)
    assert all(np.isnan(perturbed.mean_with_ci([])))


def test_the_crop_statistics_by_hand():
    import pandas as pd

    from vinepaper.analysis import crops

    rows = pd.DataFrame({"algo": ["sac"] * 4, "seed": [0, 1, 0, 1], "scenario": ["1"] * 4, "crop": ["a", "a", "b", "b"],
                         "success": [True, True, False, True], "path_length_m": [20.0, 22.0, 9.0, 30.0],
                         "avg_impassability_pct": [10.0, 20.0, 0, 40.0], "max_impassability_pct": [1.0] * 4})
    per = crops.per_crop(rows, [{"algo": "weighted_astar", "scenario": "1", "crop": "a", "path_length_m": 25.0,
                                 "avg_impassability_pct": 12.0, "max_impassability_pct": 30.0}])
    sac = per[(per["algo"] == "sac") & (per["metric"] == "avg_impassability_pct")].set_index("crop")
    assert sac.loc["a", "value"] == 15.0 and sac.loc["b", "value"] == 40.0  # the seeds that finished only
    assert sac.loc["a", "finished"] == 1.0 and sac.loc["b", "finished"] == 0.5
    t1 = pd.DataFrame({"scenario": ["1"], "metric": ["avg_impassability_pct"], "sac_median": [30.0],
                       "paper_sac": [11.4], "weighted_astar": [14.8], "paper_weighted_astar": [9.79]})
    chosen, paper = crops.reference_values(t1, ["sac", "weighted_astar"])
    assert chosen[("sac", "1", "avg_impassability_pct")] == 30.0 and paper[("weighted_astar", "1",
                                                                             "avg_impassability_pct")] == 9.79
    s = crops.summary(per, chosen, paper).set_index(["algo", "metric"]).loc[("sac", "avg_impassability_pct")]
    assert s["median"] == 27.5 and s["chosen_percentile"] == 50.0 and s["paper_percentile"] == 0.0
    assert crops.percentile_of([1, 2, 3, 4], 2) == 37.5 and np.isnan(crops.percentile_of([], 1))


def test_one_rule_judges_every_claim_by_its_interval():
    import numpy as np

    from vinepaper.analysis import verdicts

    assert verdicts.judge(91.0, 99.0, 90.0, ">=") is True  # wholly at or above
    assert verdicts.judge(80.0, 89.9, 90.0, ">=") is False  # wholly below
    assert verdicts.judge(85.0, 95.0, 90.0, ">=") is None  # straddles
    assert verdicts.judge(90.0, 95.0, 90.0, ">") is None and verdicts.judge(90.0, 95.0, 90.0, ">=") is True
    assert verdicts.judge(np.int64(3), np.float64(4), 5, "<") is True  # numpy numbers are numbers
    assert verdicts.judge(float("nan"), 4.0, 5.0, "<") is None and verdicts.judge(None, 4.0, 5.0, "<") is None
    assert verdicts.judge(1.0, 2.0, 2.0, lambda x, r: x < r) is None  # a callable, the paper findings' form
    assert verdicts.all_of([True, True]) is True and verdicts.all_of([True, None]) is None
    assert verdicts.all_of([None, False]) is False and verdicts.all_of([]) is None
    assert verdicts.any_of([True, None]) is True and verdicts.any_of([None, None]) is None
    assert verdicts.any_of([True, False]) is False


def test_one_runner_judges_every_claim_in_order():
    """verdicts.run_checks: each checker on the same keyword inputs, in the registry's order; a list is several
    claims, None none (its inputs were not given)."""
    from vinepaper.analysis import benchmarkclaims, findings, verdicts

    checks = {"a": lambda x, **_: verdicts.Claim(f"x={x}", x > 0), "b": lambda **_: None,
              "c": lambda x, **_: [verdicts.Claim("one", True), verdicts.Claim("two", None)]}
    got = verdicts.run_checks(checks, x=1, unused="ignored")
    assert [(cid, c.claim) for cid, c in got] == [("a", "x=1"), ("c", "one"), ("c", "two")]
    assert list(benchmarkclaims.CHECKS)[-1] == "hybrid" and list(findings.CHECKS)[0] == "paths_shorter_than_wastar"


def test_every_claim_is_one_type_with_one_status_rule():
    """The paper's findings, the benchmark's claims and the open questions are all verdicts.Claim: one status
    rule (holds / partial / does not hold / cannot judge) and one row for every table."""
    import pandas as pd

    from vinepaper.analysis import ablations, benchmarkclaims, findings, verdicts

    c = verdicts.Claim("x > 0", True, {"x": 1.0})
    assert (c.status, verdicts.Claim("x", True, unjudged=("S2",)).status) == ("holds", "partial")
    assert (verdicts.Claim("x", False).status, verdicts.Claim("x", None).status) == ("does not hold", "cannot judge")
    assert set(verdicts.STATUSES) == {"holds", "partial", "does not hold", "cannot judge"}
    t1 = pd.DataFrame({"scenario": ["1", "1"], "metric": ["path_length_m", "max_impassability_pct"],
                       "sac_median": [5.0, 40.0], "sac_ci_low": [4.0, 35.0], "sac_ci_high": [6.0, 45.0],
                       "sac_n": [3, 3], "weighted_astar": [7.0, 30.0]})
    paper = findings.check_claims(t1, algos=("sac",))
    assert paper["paths_shorter_than_wastar"].holds is True and paper["peaks_above_wastar"].holds is True
    assert all(type(f) is verdicts.Claim and f.id == k and f.paper for k, f in paper.items())
    empty = pd.DataFrame(columns=["controller", "profile", "agent", "algo", "kind", "legs_finished_pct", "ci_low",
                                  "ci_high", "seeds", "k_m"])
    bench = benchmarkclaims.findings(empty, empty)
    assert bench and all(type(b) is verdicts.Claim and b.holds is None for b in bench)
    text = benchmarkclaims.findings_markdown([c, *bench[:1]], "note")
    assert "- **holds** — x > 0 (x: 1.0)" in text and "- **not judged** — " in text
    legs = pd.DataFrame({"profile": ["quick"] * 4, "algo": ["sac", "sac", "sac_nomem", "sac_nomem"], "seed": [0] * 4,
                         "controller": ["raw"] * 4, "kind": ["aerial", "synthetic"] * 2, "scenario": ["a", "b"] * 2,
                         "leg": [0] * 4, "finished": [True, True, False, False]})
    answers = ablations.answers(legs, reps=50)
    assert answers and all(type(q) is verdicts.Claim and q.holds is None for q in answers)  # one seed each
