"""How much of Table 1 is the choice of test crops (``docs/model.md#crops``): every method on each test scenario's
alternative crops, set against vinepaper's chosen crop and the paper's number. Pure pandas and matplotlib."""

from __future__ import annotations

import numpy as np

from vinepaper.vocabulary import label

RESULT_FILE = "crops.csv.gz"
METRICS = ("path_length_m", "avg_impassability_pct", "max_impassability_pct")


def collect(root, agents, seed_map):
    """Every run's ``crops.csv.gz`` rows (empty where none), with ``algo`` the agent's name."""
    import pandas as pd

    from vinepaper.analysis.results import run_path

    parts = []
    for agent in agents:
        for s in seed_map.get(agent, []):
            f = run_path(root, agent, s) / RESULT_FILE
            if f.exists():
                t = pd.read_csv(f, dtype={"scenario": str, "crop": str})
                t["algo"], t["seed"] = agent, int(s)
                parts.append(t)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def per_crop(agent_rows, planner_rows):
    """One value per (method, scenario, crop, metric): an agent's median over its seeds that finished the route on
    that crop (NaN where none did) with the share that finished; a planner's own value."""
    import pandas as pd

    out = []
    for (algo, scen, crop), g in agent_rows.groupby(["algo", "scenario", "crop"], sort=False):
        fin = g[g["success"].astype(bool)]
        for m in METRICS:
            out.append({"algo": algo, "scenario": scen, "crop": crop, "metric": m,
                        "value": float(fin[m].median()) if len(fin) else np.nan,
                        "finished": len(fin) / len(g)})
    for r in planner_rows:
        for m in METRICS:
            out.append({"algo": r["algo"], "scenario": str(r["scenario"]), "crop": r["crop"], "metric": m,
                        "value": float(r[m]), "finished": 1.0})
    return pd.DataFrame(out)


def percentile_of(values, x) -> float:
    """Where ``x`` falls among ``values`` [%]: the share below it plus half the share equal (NaN if either is)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0 or not np.isfinite(x):
        return np.nan
    return float(100 * ((v < x).mean() + 0.5 * (v == x).mean()))


def summary(crops_table, chosen: dict, paper: dict):
    """Per (method, scenario, metric): the median and 5-95 % range over the alternative crops, the routes finished
    there, and the percentile at which vinepaper's chosen crop (``chosen[(algo, scenario, metric)]``, Table 1's
    value) and the paper's number (``paper[...]``) fall in that spread."""
    import pandas as pd

    rows = []
    for (algo, scen, metric), g in crops_table.groupby(["algo", "scenario", "metric"], sort=False):
        v = g["value"].to_numpy(dtype=np.float64)
        fin = v[np.isfinite(v)]
        c, p = chosen.get((algo, scen, metric), np.nan), paper.get((algo, scen, metric), np.nan)
        rows.append({"method": label(algo), "algo": algo, "scenario": scen, "metric": metric, "crops": len(g),
                     "crops_with_a_finish": int(fin.size),
                     "median": float(np.median(fin)) if fin.size else np.nan,
                     "p5": float(np.percentile(fin, 5)) if fin.size else np.nan,
                     "p95": float(np.percentile(fin, 95)) if fin.size else np.nan,
                     "finished_pct": 100 * float(g["finished"].mean()),
                     "chosen_crop": c, "chosen_percentile": percentile_of(fin, c),
                     "paper": p, "paper_percentile": percentile_of(fin, p)})
    return pd.DataFrame(rows)


def plot(crops_table, summary_table, metrics=("avg_impassability_pct", "max_impassability_pct"), order=None):
    """Per scenario and metric: each method's values over the alternative crops (box and points), vinepaper's chosen
    crop (diamond) and the paper's number (star). Returns the figure."""
    import matplotlib.pyplot as plt

    from vinepaper.analysis.plotting import AGENT_COLORS

    scens = sorted(crops_table["scenario"].unique())
    fig, axes = plt.subplots(len(metrics), len(scens), figsize=(5.5 * len(scens), 3.4 * len(metrics)), squeeze=False)
    methods = order or list(dict.fromkeys(crops_table["algo"]))
    for i, m in enumerate(metrics):
        for j, s in enumerate(scens):
            ax = axes[i, j]
            for k, a in enumerate(methods):
                t = crops_table
                g = t[(t["algo"] == a) & (t["scenario"] == s) & (t["metric"] == m)]
                v = g["value"].dropna().to_numpy()
                if v.size:
                    ax.boxplot([v], positions=[k], widths=0.5, showfliers=False)
                    ax.scatter(np.full(v.size, k) + np.linspace(-0.12, 0.12, v.size), v, s=8, alpha=0.6,
                               color=AGENT_COLORS.get(a, "0.4"))
                row = summary_table[(summary_table["algo"] == a) & (summary_table["scenario"] == s)
                                    & (summary_table["metric"] == m)]
                if len(row):
                    r = row.iloc[0]
                    ax.scatter([k + 0.3], [r["chosen_crop"]], marker="D", color="k", s=22, zorder=3)
                    if np.isfinite(r["paper"]):
                        ax.scatter([k + 0.3], [r["paper"]], marker="*", color="C3", s=60, zorder=3)
            ax.set_xticks(range(len(methods)), [label(a) for a in methods], fontsize=7, rotation=25, ha="right")
            ax.set_title(f"scenario {s}: {m.replace('_pct', ' (%)').replace('_', ' ')}", fontsize=9)
    fig.suptitle("Alternative test crops: boxes over crops; diamond: vinepaper's chosen crop; star: the paper",
                 fontsize=9)
    fig.tight_layout()
    return fig


def reference_values(t1, methods) -> tuple[dict, dict]:
    """From Table 1's numbers (:func:`vinepaper.analysis.results.table1`): ``(chosen, paper)``, each
    ``{(method, scenario, metric): value}`` — an agent's median over seeds (a planner's value) on vinepaper's chosen
    crop, and the paper's number (NaN where the paper has none)."""
    chosen, paper = {}, {}
    for r in t1.to_dict("records"):
        for a in methods:
            key = (a, str(r["scenario"]), r["metric"])
            chosen[key] = r.get(f"{a}_median", r.get(a, np.nan))
            paper[key] = r.get(f"paper_{a}", np.nan)
    return chosen, paper
