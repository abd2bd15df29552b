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
