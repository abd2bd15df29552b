"""The perturbed-rollout protocol's statistics (``docs/model.md#perturbed-protocol``): each seed's K rollouts per
scenario summarised as a mean and a spread, then a table over seeds of those means, beside the nominal single
rollout of the paper's protocol.

Input: the rows of every run's ``perturbed.csv.gz`` (:func:`collect`), one per rollout. Pure pandas; no torch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vinepaper.analysis import stats
from vinepaper.vocabulary import label

RESULT_FILE = "perturbed.csv.gz"
METRICS = ("path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps")


def collect(root, agents, seed_map):
    """Every rollout of every run of ``agents`` (``seed_map``: their seeds) that has a ``perturbed.csv.gz``, as one
    DataFrame with an ``algo`` column holding the agent's name (``"ppo@paper"`` for another profile's); an empty one
    where no run has them."""
    import pandas as pd

    from vinepaper.analysis.results import run_path

    parts = []
    for agent in agents:
        for s in seed_map.get(agent, []):
            f = run_path(root, agent, s) / RESULT_FILE
            if f.exists():
                t = pd.read_csv(f, dtype={"scenario": str})
                t["algo"], t["seed"] = agent, int(s)
                parts.append(t)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def per_seed(rows):
    """One row per (agent, seed, scenario): the K rollouts' finish rate, collision-free finish rate, mean collision
    steps (all rollouts), and the mean and standard deviation of each metric over the finished rollouts (NaN where
    none finished)."""
    import pandas as pd

    out = []
    for (algo, seed, scen), g in rows.groupby(["algo", "seed", "scenario"], sort=False):
        fin = g[g["success"].astype(bool)]
        r = {"algo": algo, "seed": int(seed), "scenario": scen, "k": len(g), "finished": len(fin),
             "finished_rate": len(fin) / len(g),
             "finished_no_collision_rate": float(((g["success"].astype(bool)) & (g["collision_steps"] == 0)).mean()),
             "collision_steps_mean": float(g["collision_steps"].mean())}
        for m in METRICS:
            r[f"{m}_mean"] = float(fin[m].mean()) if len(fin) else np.nan
            r[f"{m}_sd"] = float(fin[m].std(ddof=0)) if len(fin) else np.nan
        out.append(r)
    return pd.DataFrame(out)


def mean_with_ci(values, *, reps: int = 2000, seed: int = 0, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of ``values`` (one per seed) with a percentile bootstrap interval over them
    (``(nan, nan, nan)`` when empty; the interval is the point when there is one value)."""
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (np.nan, np.nan, np.nan)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, (reps, x.size))].mean(axis=1)
    a = (1 - confidence) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    return float(x.mean()), float(lo), float(hi)


def over_seeds(seeds_table, nominal=None, *, reps: int = 2000, seed: int = 0):
    """One row per (agent, scenario) over its seeds: the mean over seeds of the finish rate with a bootstrap
    interval over seeds, the same for collision-free finishes; each metric's median over the seeds with a finished
    rollout of the seed's mean [IQR]; the median within-seed spread of the steps (how far one rollout can be from
    another of the same weights); and, from ``nominal`` (the test evaluation rows: ``algo``, ``seed``,
    ``scenario``, ``success``), the nominal protocol's seeds finished, for comparison."""
    import pandas as pd

    rows = []
    for (algo, scen), g in seeds_table.groupby(["algo", "scenario"], sort=False):
        r = {"agent": label(algo), "algo": algo, "scenario": scen, "seeds": len(g), "k": int(g["k"].iloc[0])}
        for col, name in (("finished_rate", "finished"), ("finished_no_collision_rate", "finished_no_collision")):
            m, lo, hi = mean_with_ci(g[col], reps=reps, seed=seed)
            r[f"{name}_pct"], r[f"{name}_lo"], r[f"{name}_hi"] = 100 * m, 100 * lo, 100 * hi
        for m in METRICS:
            med, q25, q75 = stats.median_iqr(g[f"{m}_mean"])
            r[f"{m}_median"], r[f"{m}_q25"], r[f"{m}_q75"] = med, q25, q75
        r["seeds_with_a_finish"] = int(g["n_steps_mean"].notna().sum())
        r["n_steps_within_seed_sd"] = stats.median_iqr(g["n_steps_sd"])[0]
        if nominal is not None and len(nominal):
            nom = nominal[(nominal["algo"] == algo) & (nominal["scenario"].astype(str) == str(scen))]
            nom = nom[nom["seed"].isin(g["seed"])]
            r["nominal_finished"] = f"{int(nom['success'].sum())}/{len(nom)}"
        rows.append(r)
    return pd.DataFrame(rows)


def display_table(table):
    """:func:`over_seeds` as a reader sees it: percentages with their intervals, medians with their IQRs."""
    import pandas as pd

    def cell(r, m, fmt):
        if not np.isfinite(r[f"{m}_median"]):
            return "no finish"
        return (f"{r[f'{m}_median']:{fmt}} [{r[f'{m}_q25']:{fmt}}-{r[f'{m}_q75']:{fmt}}] "
                f"({r['seeds_with_a_finish']}/{r['seeds']} seeds)")

    out = []
    for r in table.to_dict("records"):
        out.append({"agent": r["agent"], "scen.": r["scenario"], "seeds": r["seeds"],
                    "nominal: seeds finished": r.get("nominal_finished", ""),
                    f"finished (of {r['k']} per seed)": f"{r['finished_pct']:.0f} % [{r['finished_lo']:.0f}-"
                                                        f"{r['finished_hi']:.0f}]",
                    "finished, no collision": f"{r['finished_no_collision_pct']:.0f} % "
                                              f"[{r['finished_no_collision_lo']:.0f}-{r['finished_no_collision_hi']:.0f}]",
                    "path (m)": cell(r, "path_length_m", ".2f"),
                    "avg impass. (%)": cell(r, "avg_impassability_pct", ".1f"),
                    "max impass. (%)": cell(r, "max_impassability_pct", ".1f"),
                    "steps": cell(r, "n_steps", ".0f"),
                    "steps, spread within a seed (sd)": (f"{r['n_steps_within_seed_sd']:.0f}"
                                                         if np.isfinite(r["n_steps_within_seed_sd"]) else "-")})
    return pd.DataFrame(out)


def files_of(root: Path, agents, seed_map) -> list[Path]:
    """The ``perturbed.csv.gz`` files :func:`collect` would read (for the pipeline's inputs and notes)."""
    from vinepaper.analysis.results import run_path

    return [run_path(root, a, s) / RESULT_FILE for a in agents for s in seed_map.get(a, [])
            if (run_path(root, a, s) / RESULT_FILE).exists()]


def plot_finished(seeds_table, table, nominal, agents):
    """Per scenario: each seed's share of its perturbed rollouts finished (dots), the mean over seeds with its
    bootstrap interval (diamond), and the nominal rollout's outcome (x: 0 or 100 %). Returns the figure."""
    import matplotlib.pyplot as plt

    from vinepaper.analysis.plotting import AGENT_COLORS

    scens = sorted(seeds_table["scenario"].unique())
    fig, axes = plt.subplots(1, len(scens), figsize=(11, 3.6), sharey=True, squeeze=False)
    for ax, scen in zip(axes[0], scens, strict=True):
        g = seeds_table[seeds_table["scenario"] == scen]
        for i, a in enumerate(agents):
            sub = g[g["algo"] == a]
            if not len(sub):
                continue
            jitter = np.linspace(-0.15, 0.15, len(sub))
            ax.scatter(i + jitter, 100 * sub["finished_rate"], s=14, color=AGENT_COLORS.get(a), alpha=0.8)
            row = table[(table["algo"] == a) & (table["scenario"] == scen)].iloc[0]
            ax.errorbar(i + 0.3, row["finished_pct"], yerr=[[row["finished_pct"] - row["finished_lo"]],
                                                            [row["finished_hi"] - row["finished_pct"]]],
                        fmt="D", color="k", ms=4, capsize=3)
            nom = nominal[(nominal["algo"] == a) & (nominal["scenario"].astype(str) == str(scen))]
            ax.scatter(np.full(len(nom), i - 0.3), 100 * nom["success"].astype(float), marker="x", color="0.4", s=18)
        ax.set_xticks(range(len(agents)), [label(a) for a in agents], fontsize=7, rotation=25, ha="right")
        ax.set_title(f"scenario {scen}")
        ax.set_ylim(-5, 105)
    axes[0, 0].set_ylabel("rollouts finished per seed [%]")
    fig.suptitle(f"Perturbed starts: each dot a seed ({int(seeds_table['k'].max())} rollouts); diamond: mean over "
                 "seeds, 95 % CI; x: the nominal rollout (0 or 100 %)", fontsize=9)
    return fig
