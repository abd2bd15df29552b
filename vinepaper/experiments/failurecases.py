"""The benchmark's failure cases (notebook 07's gallery): for each way a raw leg ended unfinished
(:func:`vinepaper.experiments.benchmark.failure_mode`), the first few such legs of the leg tables, each driven again
from its committed policy so that its trajectory can be drawn. The test crops are left out (they are Table 1's)."""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class FailureCase:
    """One unfinished raw leg: how it failed, its row of the leg table, its scenario cut to that leg (two
    waypoints) and the leg driven again (:class:`vinepaper.experiments.benchmark.LegRun`)."""

    mode: str
    row: dict
    scenario: object  # vinepaper.sim.benchmark.BenchmarkScenario
    run: object  # vinepaper.experiments.benchmark.LegRun


def failure_cases(legs, scenarios, sources: dict, n: int) -> list[FailureCase]:
    """Up to ``n`` unfinished raw legs of ``legs`` (the leg tables, with ``profile``, ``algo``, ``seed`` and
    ``failure`` columns) per failure mode, the modes in the order they first appear and each mode's legs in the
    table's order; ``scenarios`` are the benchmark's, ``sources`` ``{profile: (root, {agent: [seeds]})}`` where each
    profile's committed runs are (:attr:`vinepaper.experiments.runtables.Sources.runs`)."""
    from vinepaper.agents import load_policy
    from vinepaper.experiments import benchmark as eb
    from vinepaper.paths import POLICY_FILE, RunId

    if n < 0:
        raise ValueError(f"the number of failure cases per mode must be >= 0, got {n}")
    by_name = {s.name: s for s in scenarios}
    unfinished = legs[(legs["controller"] == "raw") & ~legs["finished"] & (legs["kind"] != "test")]
    chosen = unfinished.groupby("failure").head(n)
    cases = []
    for mode in dict.fromkeys(chosen["failure"]):
        for _, row in chosen[chosen["failure"] == mode].iterrows():
            sc = by_name[row["scenario"]]
            rid = RunId(row["profile"], row["algo"], int(row["seed"]))
            policy = load_policy(rid.algo, sources[rid.profile][0] / rid.name / POLICY_FILE)
            one = replace(sc, waypoints=sc.waypoints[row["leg"]:row["leg"] + 2])
            cases.append(FailureCase(mode, row.to_dict(), one, eb.run_legs(policy, [one], "raw")[0]))
    return cases


def plot_failure_cases(cases: list[FailureCase], n: int, name=None):
    """A figure of :func:`failure_cases`: a row per failure mode, ``n`` columns, each case's map, trajectory and
    waypoints, titled with its mode, agent (``name(algo, profile)``; default
    :func:`vinepaper.analysis.generalisation.agent_name`), seed, scenario and leg."""
    import matplotlib.pyplot as plt
    import numpy as np

    from vinepaper.analysis.generalisation import agent_name
    from vinepaper.analysis.plotting import plot_map, plot_trajectory, plot_waypoints

    if n < 1 or not cases:
        raise ValueError(f"a gallery needs at least one case and one column, got {len(cases)} cases and n = {n}")
    name = name or agent_name
    modes = list(dict.fromkeys(c.mode for c in cases))
    fig, axes = plt.subplots(len(modes), n, figsize=(3.2 * n, 3.4 * len(modes)), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for i, mode in enumerate(modes):
        for ax, case in zip(axes[i], [c for c in cases if c.mode == mode], strict=False):
            row, run = case.row, case.run
            ax.axis("on")
            plot_map(case.scenario.map, ax=ax)
            plot_trajectory(np.column_stack([run.points, run.thetas]), ax=ax, color="C1", lw=1.4)
            plot_waypoints(case.scenario.waypoints, ax=ax)
            ax.set_title(f"{mode}: {name(row['algo'], row['profile'])} seed {int(row['seed'])}\n"
                         f"{case.scenario.name} leg {row['leg']}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    return fig
