"""From all runs of a profile to the paper's Table 1, its figures' data and the score matrix (notebook 06).

Everything here is a function of files the pipeline wrote: each run's ``evaluation.json`` and traces
(:mod:`vinepaper.sim.trace`), its ``episodes.csv`` and ``eval.csv`` (written by training), and the baselines
table of notebook 03. It never imports the training or evaluation code. Plots live in
:mod:`vinepaper.analysis.plotting`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vinepaper import vocabulary
from vinepaper.analysis import stats
from vinepaper.analysis.findings import (  # noqa: F401  (the findings have a module of their own; reachable here)
    CHECKS,
    check_claims,
    findings,
    stand_in,
)
from vinepaper.analysis.learning import (  # noqa: F401  (so have the learning summaries)
    _span,
    campaign_table,
    eval_curves,
    fresh_summary,
    fresh_table,
    learning_summary,
    training_curves,
    training_success_table,
)
from vinepaper.analysis.paper import paper_entry, paper_value
from vinepaper.analysis.plotting import agent_label
from vinepaper.analysis.runs import (  # noqa: F401  (and the run discovery)
    _pairs,
    discover,
    evaluated,
    known_algos,
    read_episodes,
    run_name,
    run_path,
    seed_sets,
    set_apart,
    split_agent,
)
from vinepaper.analysis.verdicts import STATUSES  # noqa: F401  (the four statuses of a claim)
from vinepaper.io import atomic_write
from vinepaper.sim.robot import TORQUE_FIELDS
from vinepaper.sim.trace import load_results

AGENTS = vocabulary.PAPER_AGENTS  # the paper's three, in its order
PAPER_AGENTS = frozenset(AGENTS)
METRIC_LABELS = {"path_length_m": "path (m)", "avg_impassability_pct": "avg impass. (%)",
                 "max_impassability_pct": "max impass. (%)", "n_steps": "steps"}




def collect(runs_root, algos, seeds):
    """One row per (algo, seed, scenario) from ``runs_root/<algo>-seed<seed>/evaluation.json``.

    :param seeds: one list for every agent, or ``{algo: [seeds]}``.

    :raises FileNotFoundError: naming every missing evaluation (run the pipeline, or evaluate them).
    """
    import pandas as pd

    runs_root = Path(runs_root)
    rows, missing = [], []
    for algo, seed in _pairs(algos, seeds):
        path = run_path(runs_root, algo, seed) / "evaluation.json"
        if not path.exists():
            missing.append(str(path))
            continue
        for row in load_results(path)["rows"]:
            rows.append({"algo": algo, "seed": int(seed), **row})
    if missing:
        raise FileNotFoundError("no evaluation for: " + ", ".join(missing) +
                                " (vinepaper results runs the missing steps)")
    return pd.DataFrame(rows)


def score_matrix(df, metric: str, algos=None) -> dict[str, np.ndarray]:
    """``{algo: (num_seeds, num_scenarios)}`` of ``metric`` (rliable's layout; scenarios in sorted order)."""
    algos = list(algos or dict.fromkeys(df["algo"]))
    out = {}
    for algo in algos:
        sub = df[df["algo"] == algo].pivot(index="seed", columns="scenario", values=metric).sort_index(axis=1)
        out[algo] = sub.to_numpy(dtype=np.float64)
    return out


def statistics_tables(df, algos, *, reps: int = 2000):
    """rliable's statistics of every metric (notebook 06): ``(iqm, improvement)``, one row per (metric, agent) with
    the interquartile mean over the ``(seeds, scenarios)`` score matrix and its 95 % stratified bootstrap interval
    (``iqm``, ``ci_lo``, ``ci_hi``), and one per (metric, agent pair) with the probability of improvement."""
    import pandas as pd

    iqm_rows, poi_rows = [], []
    for metric in stats.METRICS:
        scores = score_matrix(df, metric, algos)
        for algo, (p, lo, hi) in stats.iqm_with_ci(scores, reps=reps).items():
            iqm_rows.append({"metric": metric, "algo": algo, "iqm": p, "ci_lo": lo, "ci_hi": hi})
        for r in stats.improvement_matrix(scores, reps=reps):
            poi_rows.append({"metric": metric, **r})
    return pd.DataFrame(iqm_rows), pd.DataFrame(poi_rows)


def baseline_values(baselines_csv) -> dict:
    """``{(scenario, metric): {"weighted_astar": x, "straight_line": y}}`` from notebook 03's Table 1 file."""
    import pandas as pd

    b = pd.read_csv(baselines_csv, dtype={"scenario": str})
    out: dict = {}
    for r in b.itertuples(index=False):
        out.setdefault((r.scenario, r.metric), {})[r.method] = float(r.vinepaper)
    return out


def table1(df, baselines: dict | None = None, algos=AGENTS, finished_only: bool = True):
    """Table 1: per scenario and metric, each agent's median and interquartile range over seeds, beside W-A*
    and the straight line, and the paper's values.

    Path length and impassability describe a route, so by default only the seeds that reached every waypoint
    count (``finished_only``): a run that stalls or spins has a short "path" that is no route at all.

    Numeric columns ``<algo>_median``, ``<algo>_q25``, ``<algo>_q75``, ``<algo>_ci_low`` and ``<algo>_ci_high`` (a
    95 % bootstrap interval of the median over the seeds counted, :func:`stats.median_ci`; none under three seeds),
    ``<algo>_n`` (seeds counted),
    ``<algo>_seeds`` (seeds evaluated), ``weighted_astar``, ``straight_line``; ``paper_<method>`` (the paper's
    median); and a formatted ``<algo>`` column ``"median [q25-q75]"``, followed by ``(k/n finished)`` when some
    seeds did not finish and ``"not finished (0/n)"`` when none did.
    """
    import pandas as pd

    baselines = baselines or {}
    rows = []
    for scenario in sorted(df["scenario"].astype(str).unique()):
        for metric in stats.METRICS:
            row = {"scenario": scenario, "metric": metric}
            for algo in algos:
                sub = df[(df["algo"] == algo) & (df["scenario"].astype(str) == scenario)]
                counted = sub[sub["success"].astype(bool)] if finished_only else sub
                med, q25, q75 = stats.median_iqr(counted[metric])
                ci_low, ci_high = stats.median_ci(counted[metric])
                k, n = len(counted), len(sub)
                text = "-" if np.isnan(med) else f"{med:.2f} [{q25:.2f}-{q75:.2f}]"
                if finished_only and k == 0 and n:
                    text = f"not finished (0/{n})"
                elif finished_only and k < n:
                    text += f" ({k}/{n} finished)"
                row.update({f"{algo}_median": med, f"{algo}_q25": q25, f"{algo}_q75": q75, f"{algo}_ci_low": ci_low,
                            f"{algo}_ci_high": ci_high, f"{algo}_n": k, f"{algo}_seeds": n, algo: text})
            for method in ("weighted_astar", "straight_line"):
                row[method] = baselines.get((scenario, metric), {}).get(method, np.nan)
            for method in (*algos, "weighted_astar", "straight_line"):
                v = paper_value(scenario, metric, split_agent(method)[0])
                row[f"paper_{method}"] = np.nan if v is None else v
            rows.append(row)
    return pd.DataFrame(rows)


def completion_rows(df, algos=AGENTS) -> list[dict]:
    """Table 1's rows over every seed, per scenario: how many seeds finished the route, and how many finished it
    without a single step in collision, each as ``k/n [95 % Wilson interval]`` (:func:`stats.wilson_interval`).
    The metric cells below them count finished seeds only; these rows say how many that is."""
    rows = []
    for scenario in sorted(df["scenario"].astype(str).unique()):
        for label, ok in (("finished (all seeds)", lambda s: s["success"].astype(bool)),
                          ("finished, no collision",
                           lambda s: s["success"].astype(bool) & (s["collision_steps"] == 0))):
            out = {"scen.": scenario, "metric": label}
            for algo in algos:
                sub = df[(df["algo"] == algo) & (df["scenario"].astype(str) == scenario)]
                k, n = int(ok(sub).sum()), len(sub)
                lo, hi = stats.wilson_interval(k, n)
                out[agent_label(algo)] = "-" if n == 0 else f"{k}/{n} [{100 * lo:.0f}-{100 * hi:.0f} %]"
            rows.append(out)
    return rows


def table1_display(t1, algos=AGENTS, df=None):
    """The printed form: formatted medians [IQR] beside the paper's, one row per scenario and metric; with the
    evaluations ``df``, each scenario's rows open with :func:`completion_rows` (over every seed, with intervals),
    so the medians over finished seeds never stand alone."""
    import pandas as pd

    rows = []
    completion = {}
    for r in completion_rows(df, algos) if df is not None else []:
        completion.setdefault(r["scen."], []).append(r)
    for r in t1.to_dict("records"):
        if r["metric"] == stats.METRICS[0]:
            rows += completion.pop(str(r["scenario"]), [])
        out = {"scen.": r["scenario"], "metric": METRIC_LABELS.get(r["metric"], r["metric"])}
        for algo in algos:
            out[agent_label(algo)] = r[algo]
            if algo in PAPER_AGENTS:  # vinepaper's own variants have no published column
                paper = paper_entry(r["scenario"], r["metric"], algo)
                cell = "" if paper is None else f"{paper[0]:.2f} [{paper[1]:.2f}-{paper[2]:.2f}]"
                out[f"{algo.upper()} paper"] = cell
        for method, label in ((m, vocabulary.label(m)) for m in ("weighted_astar", "straight_line")):
            v, p = r[method], r[f"paper_{method}"]
            out[label] = "-" if np.isnan(v) else f"{v:.2f}"
            out[f"{label} paper"] = "-" if np.isnan(p) else f"{p:.2f}"
        rows.append(out)
    columns = next((list(r) for r in rows if r["metric"] in METRIC_LABELS.values()), None)
    return pd.DataFrame(rows, columns=columns)


def success_table(df, algos=AGENTS):
    """Per agent and scenario: seeds, seeds that reached every waypoint, median steps (all seeds; and the
    finished seeds only, NaN where none finished), median steps in collision."""
    import pandas as pd

    rows = []
    for algo in algos:
        for scenario, sub in df[df["algo"] == algo].groupby("scenario"):
            done = sub[sub["success"].astype(bool)]["n_steps"]
            rows.append({"algo": algo, "scenario": str(scenario), "seeds": len(sub),
                         "completed": int(sub["success"].sum()),
                         "median_steps": float(np.median(sub["n_steps"])),
                         "median_steps_finished": float(np.median(done)) if len(done) else np.nan,
                         "median_collision_steps": float(np.median(sub["collision_steps"]))})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------- training curves
def lagged_correlation(x, y, max_lag: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation of ``x[t + lag]`` with ``y[t]`` for ``lag`` in ``[-max_lag, max_lag]``.

    A peak at a positive lag means ``x`` follows ``y`` by that many steps (for Sec. 5.2: a speed drop some
    steps after an impassability rise shows as a negative peak at a positive lag).
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1-D of one length, got {x.shape} and {y.shape}")
    lags = np.arange(-max_lag, max_lag + 1)
    r = np.full(len(lags), np.nan)
    for k, lag in enumerate(lags):
        a, b = (x[lag:], y[: len(y) - lag]) if lag >= 0 else (x[:lag], y[-lag:])
        if len(a) > 2 and a.std() > 0 and b.std() > 0:
            r[k] = np.corrcoef(a, b)[0, 1]
    return lags, r


def speed_terrain_summary(traces: dict, max_lag: int = 60):
    """Per (agent, scenario) trace: zero-lag correlation of forward speed and impassability, and the lag and
    value of the most negative lagged correlation (speed following terrain)."""
    import pandas as pd

    rows = []
    for (algo, scenario), tr in traces.items():
        v, imp = tr.states[1:, 3], tr.impassability[1:]
        lags, r = lagged_correlation(v, imp, max_lag)
        pos = lags >= 0
        k = int(np.nanargmin(np.where(pos, r, np.nan))) if np.isfinite(r[pos]).any() else None
        rows.append({"algo": algo, "scenario": scenario, "r_zero_lag": float(r[lags == 0][0]),
                     "most_negative_lag": None if k is None else int(lags[k]),
                     "most_negative_r": None if k is None else float(r[k]), "peak_speed": float(np.abs(v).max()),
                     "steps": len(v)})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------ torques
def torque_summary(traces: dict, limit: float | None = None):
    """Per (agent, seed, scenario) trace: how the four track torques were used along the rollout.

    ``at_limit_pct`` is the share of control steps in which at least one torque sits at the env's clip
    (``|tau| >= limit`` up to 1e-6 N m): a policy whose output has saturated shows it here whatever its
    network computes. ``mean_abs_torque`` [N m] and ``mean_torque_*`` (signed, per track) show how it drives;
    a spin in place has large opposite left and right means.

    :param traces: ``{(algo, seed, scenario): Trace}`` (or ``{(algo, scenario): Trace}``).
    :param limit: [N m] the clip; default the MDP's ``action_limit`` (eq. 7).
    """
    import pandas as pd

    from vinepaper.sim.mdp import MDPParams

    limit = MDPParams().action_limit if limit is None else limit

    rows = []
    for key, tr in traces.items():
        a = np.asarray(tr.actions, dtype=np.float64).reshape(-1, len(TORQUE_FIELDS))
        if len(a) == 0:
            continue
        at = np.abs(a) >= limit - 1e-6
        row = dict(zip(("algo", "seed", "scenario") if len(key) == 3 else ("algo", "scenario"), key, strict=True))
        row.update({"steps": len(a), "at_limit_pct": 100.0 * float(at.any(axis=1).mean()),
                    "mean_abs_torque": float(np.abs(a).mean())})
        row.update({f"mean_torque_{n.lower()}": float(m) for n, m in zip(TORQUE_FIELDS, a.mean(0), strict=True)})
        rows.append(row)
    return pd.DataFrame(rows)


def save_scores(path, df) -> Path:
    """The full per-seed score matrix (every metric of every run on every scenario) as CSV, atomically."""
    path = Path(path)
    cols = ["algo", "seed", "scenario", "success", *stats.METRICS, "n_steps", "collision_steps"]
    table = df[[c for c in cols if c in df]].sort_values(["algo", "seed", "scenario"])
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False))
    return path


def provenance(profile: str, seeds, note: str) -> str:
    """The line stamped on every results figure and table: profile, seeds (per agent where they differ), map."""
    if isinstance(seeds, dict) and len({tuple(v) for v in seeds.values()}) == 1:
        seeds = next(iter(seeds.values()))
    if isinstance(seeds, dict):
        per = ", ".join(f"{agent_label(a)} {list(v)}" for a, v in seeds.items())
        return f"profile {profile}, seeds {per}; {note}"
    return f"profile {profile}, seeds {list(seeds)}; {note}"


def torque_use_summary(torques):
    """Per agent, over every seed's test rollouts (:func:`torque_summary`): the share of control steps with a torque
    at the clip (median and range) and the median |torque|. What docs/results.md quotes."""
    import pandas as pd

    from vinepaper.analysis.plotting import agent_label

    rows = []
    for algo, g in torques.groupby("algo", sort=False):
        rows.append({"agent": agent_label(algo), "rollouts": len(g),
                     "steps at the clip (median)": f"{g['at_limit_pct'].median():.1f} %",
                     "steps at the clip (range)": _span(g["at_limit_pct"], ".1f") + " %",
                     "median abs. torque (N m)": f"{g['mean_abs_torque'].median():.2f}"})
    return pd.DataFrame(rows)
