"""Notebook 06's composite figures from their tables: Fig. 5's panels, ticks and reference lines, and the IQM
summary's rows."""

import matplotlib

matplotlib.use("Agg")

import pandas as pd

from vinepaper.analysis import figures, stats


def _scores():
    rows = []
    for scenario in ("1", "2"):
        for algo, n_done in (("sac", 3), ("ppo", 1)):
            for seed in range(3):
                rows.append({"scenario": scenario, "algo": algo, "seed": seed, "success": seed < n_done,
                             "path_length_m": 30.0 + seed, "avg_impassability_pct": 10.0 + seed,
                             "max_impassability_pct": 50.0 + seed})
    return pd.DataFrame(rows)


def test_fig5_has_a_row_per_scenario_ticks_that_count_finished_seeds_and_the_planners_as_lines():
    base = {("1", "path_length_m"): {"weighted_astar": 31.5, "straight_line": 28.0}}
    fig = figures.fig5_metrics_over_seeds(_scores(), ["sac", "ppo"], base)
    assert len(fig.axes) == 2 * len(stats.METRICS)
    first = fig.axes[0]
    assert first.get_title() == "scenario 1"
    assert [t.get_text().splitlines()[-1] for t in first.get_xticklabels()] == ["3/3 finished", "1/3 finished"]
    levels = sorted(round(float(line.get_ydata()[0]), 6) for line in first.get_lines()
                    if len(set(line.get_ydata())) == 1 and len(line.get_ydata()) == 2)
    assert 31.5 in levels and 28.0 in levels  # W-A* and the straight line


def test_the_iqm_summary_has_one_point_per_agent_and_metric_with_its_interval():
    table = pd.DataFrame([{"metric": m, "algo": a, "iqm": 1.0 + k, "ci_lo": 0.5 + k, "ci_hi": 1.5 + k}
                          for m in stats.METRICS for k, a in enumerate(("sac", "ppo"))])
    fig = figures.iqm_summary(table)
    assert len(fig.axes) == len(stats.METRICS)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["SAC", "PPO"]
    assert "IQM of path (m)" in ax.get_xlabel()
    assert len(ax.containers) == 2  # an error bar per agent
