"""The benchmark's summary tables that notebook 07 shows and the README quotes: the planners per scenario and the
legs finished per agent and agent-free controller, one column per scenario kind."""

from __future__ import annotations

import numpy as np
import pandas as pd


def planners_per_scenario(rows) -> pd.DataFrame:
    """Per scenario kind, scenario and planner (the rows of
    :func:`vinepaper.experiments.benchmark.planner_rows`, one per leg): its legs, their total path length [m], mean
    and peak impassability [%] and total planning time [ms], rounded to 0.01."""
    planners = pd.DataFrame(rows)
    return planners.groupby(["kind", "scenario", "planner"], sort=False).agg(
        legs=("leg", "size"), path_length_m=("path_length_m", "sum"),
        avg_impassability_pct=("avg_impassability_pct", "mean"), max_impassability_pct=("max_impassability_pct", "max"),
        plan_ms=("plan_ms", "sum")).round(2).reset_index()


def legs_finished_summary(finished, free, kinds, label) -> pd.DataFrame:
    """One row per agent on the raw waypoints (``finished``:
    :func:`vinepaper.analysis.generalisation.legs_finished_table`), its legs finished (%) per scenario kind with the
    95 % interval (``"95.0 [90.1-98.2]"``), then one row per agent-free controller (``free``: their leg rows,
    ``controller`` and ``finished``), named by ``label(controller)``, its legs finished (%). Columns: ``agent`` and
    each of ``kinds`` (the scenario sets' order) that an agent was driven on."""
    raw = finished[finished["controller"] == "raw"]
    shown = raw.assign(legs_finished=[f"{p:.1f} [{lo:.1f}-{hi:.1f}]" for p, lo, hi in
                                      zip(raw["legs_finished_pct"], raw["ci_low"], raw["ci_high"], strict=True)])
    shown = shown.pivot_table(index="agent", columns="kind", values="legs_finished", aggfunc="first", sort=False)
    shown = shown.reindex(columns=[k for k in kinds if k in shown.columns]).reset_index()
    for name, g in free.groupby("controller", sort=False):
        done = g.groupby("kind")["finished"].mean().mul(100).round(1)
        shown.loc[len(shown)] = [label(name), *[f"{done.get(k, np.nan):.1f}" for k in shown.columns[1:]]]
    return shown
