"""Notebook 06's composite figures, drawn from its tables: Fig. 5 (Table 1's metrics over seeds, per test scenario,
with the planners as reference lines) and the IQM summary (:func:`vinepaper.analysis.results.statistics_tables`)."""

from __future__ import annotations

import numpy as np

from vinepaper.analysis import stats
from vinepaper.analysis.plotting import AGENT_COLORS, agent_label, plot_box_seeds
from vinepaper.analysis.results import METRIC_LABELS


def fig5_metrics_over_seeds(df, agents, base: dict):
    """Fig. 5: a row per test scenario of ``df`` (one row per evaluated seed and scenario, with ``success``), a
    column per metric of :data:`vinepaper.analysis.stats.METRICS`; the finished seeds of each of ``agents`` as a box
    with every seed a point, each tick saying how many of the agent's seeds finished; weighted A* (and, for the path
    length, the straight line) from ``base`` (:func:`vinepaper.analysis.results.baseline_values`) as reference
    lines."""
    import matplotlib.pyplot as plt

    scen = sorted(df["scenario"].astype(str).unique())
    fig, axes = plt.subplots(len(scen), 3, figsize=(13, 3.8 * len(scen)), squeeze=False)
    for i, s in enumerate(scen):
        sub = df[df["scenario"].astype(str) == s]
        finished = sub[sub["success"].astype(bool)]
        ticks = [agent_label(a).replace(" (", "\n(")
                 + f"\n{(finished['algo'] == a).sum()}/{(sub['algo'] == a).sum()} finished" for a in agents]
        for j, metric in enumerate(stats.METRICS):
            ref = {"W-A*": base.get((s, metric), {}).get("weighted_astar", np.nan)}
            if metric == "path_length_m":
                ref["straight"] = base.get((s, metric), {}).get("straight_line", np.nan)
            plot_box_seeds(finished, metric, order=agents, ax=axes[i, j], reference=ref, ylabel=METRIC_LABELS[metric])
            axes[i, j].set_xticks(range(len(agents)), ticks, fontsize=8)
            axes[i, j].set_title(f"scenario {s}", fontsize=10)
    fig.tight_layout()
    return fig


def iqm_summary(iqm_table):
    """Each agent's IQM of every metric of :data:`vinepaper.analysis.stats.METRICS` with its 95 % interval
    (``iqm_table``: :func:`vinepaper.analysis.results.statistics_tables`' first table), one panel per metric."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.2))
    for ax, metric in zip(axes, stats.METRICS, strict=True):
        sub = iqm_table[iqm_table["metric"] == metric].reset_index(drop=True)
        for k, r in sub.iterrows():
            ax.errorbar(r["iqm"], k, xerr=[[r["iqm"] - r["ci_lo"]], [r["ci_hi"] - r["iqm"]]], fmt="o",
                        color=AGENT_COLORS.get(r["algo"]), capsize=4)
        ax.set_yticks(range(len(sub)), [agent_label(a) for a in sub["algo"]])
        ax.set_xlabel(f"IQM of {METRIC_LABELS[metric]} (95 % CI)")
    fig.tight_layout()
    return fig
