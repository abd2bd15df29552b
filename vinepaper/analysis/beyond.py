"""Every controller on the benchmark in one table and one picture (notebook 08, ``docs/model.md#beyond``): the
agents on the raw waypoints and as the hybrid at their validation-chosen ``k``, and the agent-free controllers
(weighted A* + the pure-pursuit tracker, + MPPI).

Per controller and seed, on each kind of scenario (aerial, synthetic, the two tests): legs finished, the median
control steps and the median average and peak impassability over the finished legs, collision steps per leg,
compute per control step, and a **BARN-style score** (after the BARN challenge's metric, Perille et al. 2020): per
leg ``finished x OT / clip(AT, OT, 8 OT)`` with ``AT`` the leg's time (steps x 0.05 s) and ``OT`` weighted A*'s path
length at the MDP's free-ground safe speed (2 m/s, eq. 13), averaged over legs: 1 for a leg finished in the optimal
time, 0.5 at twice it, down to 0.125 at eight times, 0 unfinished. (BARN clips from below at a multiple of OT,
its robots being far from their optimal time; the robots here come close to theirs, and such a clip would give
nearly every finished leg the same score.) A controller is on the **Pareto front** of a
kind when no other is at least as good on all three of median steps, median average impassability and legs
finished and better on one.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vinepaper.analysis import verdicts
from vinepaper.analysis.generalisation import agent_name, controller_label
from vinepaper.analysis.stats import draw_counts, weighted_median
from vinepaper.sim.mdp import RewardParams
from vinepaper.sim.robot import DT  # [s] the control step

V_OPT = RewardParams().v_safe_max  # [m/s] the safe speed on free ground (v_safe at T_diff = 0, eq. 13): OT's speed
METRICS = ("legs_finished_pct", "steps", "avg_impass_pct", "max_impass_pct", "collision_steps_per_leg",
           "ms_per_step", "barn_score")


def barn_score(finished, n_steps, optimal_m) -> np.ndarray:
    """The BARN-style score of legs: ``finished x OT / clip(AT, OT, 8 OT)``, ``AT = n_steps x DT``,
    ``OT = optimal_m / V_OPT`` (0 where the leg has no optimal length)."""
    f = np.asarray(finished, dtype=bool)
    at = np.asarray(n_steps, dtype=np.float64) * DT
    ot = np.asarray(optimal_m, dtype=np.float64) / V_OPT
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(f & (ot > 0), ot / np.clip(at, ot, 8 * ot), 0.0)
    return np.nan_to_num(s)


def fallback_name(algo: str, profile: str) -> str:
    """The name tables give a path agent with its fallback switch (``"W-A* + SAC on the path [beyond] + fallback"``)."""
    return f"{agent_name(algo, profile)} + fallback"


def select(legs: pd.DataFrame, chosen: pd.DataFrame | None) -> pd.DataFrame:
    """The rows shown: each agent raw and as the hybrid at its chosen ``k`` (:func:`vinepaper.analysis.
    generalisation.choose_k`; none without a choice), a path agent with its fallback switch
    (:mod:`vinepaper.experiments.fallback`) and every agent-free controller; a ``method`` column names each
    (``"SAC"``, ``"SAC + W-A* (k = 1 m)"``, ``"... + fallback"``, ``"W-A* + MPPI"``)."""
    legs = pd.DataFrame(legs)
    pick = {} if chosen is None else {(p, a): k for p, a, k in zip(chosen["profile"], chosen["algo"], chosen["k_m"],
                                                                    strict=True)}
    keep, names = [], []
    for c, p, a, k in zip(legs["controller"], legs["profile"], legs["algo"], legs["k_m"], strict=True):
        label = controller_label(c)
        if label is not None:
            keep.append(True)
            names.append(label)
        elif c == "raw":
            keep.append(True)
            names.append(agent_name(a, p))
        elif c == "fallback":  # the agent with the tracker taking over near rough ground (its chosen threshold)
            keep.append(True)
            names.append(fallback_name(a, p))
        else:
            ok = c == "hybrid" and np.isclose(pick.get((p, a), np.nan), k)
            keep.append(bool(ok))
            names.append(f"{agent_name(a, p)} + W-A* (k = {k:g} m)" if ok else "")
    return legs.assign(method=names)[keep]


def with_optimal(legs: pd.DataFrame, planners: pd.DataFrame) -> pd.DataFrame:
    """``legs`` with ``optimal_m``: weighted A*'s path length of each leg (``planners``: the rows of
    :func:`vinepaper.experiments.benchmark.planner_rows`), the BARN score's optimal length."""
    wa = planners[planners["planner"] == "weighted_astar"].set_index(["scenario", "leg"])["path_length_m"]
    return legs.assign(optimal_m=[wa.get((s, int(k)), np.nan) for s, k in zip(legs["scenario"], legs["leg"],
                                                                              strict=True)])



def per_seed(legs: pd.DataFrame, planners: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per (method, seed, kind) of :func:`select`'s rows: :data:`METRICS`. ``planners``: weighted A*'s
    rows of :func:`vinepaper.experiments.benchmark.planner_rows` (its path length per leg: the optimal length),
    unless ``legs`` has it already (:func:`with_optimal`)."""
    legs = legs if "optimal_m" in legs else with_optimal(legs, planners)
    rows = []
    for (method, seed, kind), g in legs.groupby(["method", "seed", "kind"], sort=False):
        f = g[g["finished"].astype(bool)]
        steps = g["n_steps"].sum()
        rows.append({"method": method, "seed": int(seed), "kind": kind, "algo": g["algo"].iloc[0],
                     "controller": g["controller"].iloc[0], "legs": len(g),
                     "legs_finished_pct": 100.0 * float(g["finished"].mean()),
                     "steps": float(f["n_steps"].median()) if len(f) else np.nan,
                     "avg_impass_pct": float(f["avg_impassability_pct"].median()) if len(f) else np.nan,
                     "max_impass_pct": float(f["max_impassability_pct"].median()) if len(f) else np.nan,
                     "collision_steps_per_leg": float(g["collision_steps"].mean()),
                     "ms_per_step": float((g["plan_ms"] + g["inference_ms"]).sum() / steps) if steps else np.nan,
                     "barn_score": float(barn_score(g["finished"], g["n_steps"], g["optimal_m"]).mean())})
    return pd.DataFrame(rows)


#: the metrics of :func:`per_seed` that are means over legs, and those that are medians over finished legs
_MEANS = {"legs_finished_pct": "finished", "collision_steps_per_leg": "collision_steps", "barn_score": "barn"}
_MEDIANS = {"steps": "n_steps", "avg_impass_pct": "avg_impassability_pct", "max_impass_pct": "max_impassability_pct"}


def summary(seeds: pd.DataFrame, legs: pd.DataFrame, *, reps: int = 2000, seed: int = 0,
            level: float = 0.95) -> pd.DataFrame:
    """Per (method, kind): the median over seeds of each metric of :func:`per_seed` (``seeds``), with a bootstrap
    interval over seeds and scenarios (``legs``: :func:`select`'s rows with ``optimal_m``, as :func:`per_seed` reads
    them): each resample draws the scenarios with replacement and, independently, the seeds, recomputes each seed's
    metric on its legs of the drawn scenarios and takes the median over the drawn seeds (seeded: the same interval
    every time; a controller with one run gets an interval over scenarios alone). Compute per step is a
    measurement and gets none. ``pareto``: on the kind's front (:func:`pareto_front`)."""
    if "optimal_m" not in legs:
        raise ValueError("summary needs the legs with their optimal length: beyond.with_optimal(legs, planners)")
    rows = []
    for (method, kind), g in seeds.groupby(["method", "kind"], sort=False):
        row = {"method": method, "kind": kind, "algo": g["algo"].iloc[0], "controller": g["controller"].iloc[0],
               "seeds": int(g["seed"].nunique())}
        lg = legs[(legs["method"] == method) & (legs["kind"] == kind)]
        boot = _bootstrap(lg, reps=reps, seed=seed)
        for m in METRICS:
            v = g[m].to_numpy(dtype=np.float64)
            row[m] = float(np.nanmedian(v)) if np.isfinite(v).any() else np.nan
            b = boot.get(m)
            ok = b is not None and np.isfinite(b).any()
            lo, hi = np.nanquantile(b, [(1 - level) / 2, (1 + level) / 2]) if ok else (np.nan, np.nan)
            row[f"{m}_ci_low"], row[f"{m}_ci_high"] = float(lo), float(hi)
        rows.append(row)
    out = pd.DataFrame(rows)
    out["pareto"] = False
    for _kind, g in out.groupby("kind", sort=False):
        out.loc[g.index, "pareto"] = pareto_front(g)
    return out


def _bootstrap(legs: pd.DataFrame, *, reps: int, seed: int) -> dict[str, np.ndarray]:
    """``{metric: (reps,) resampled medians over seeds}`` for one method on one kind (see :func:`summary`)."""
    seeds, scen = sorted(legs["seed"].unique()), sorted(legs["scenario"].unique())
    if not seeds or not scen:
        return {}
    rng = np.random.default_rng(seed)
    si = rng.integers(len(seeds), size=(reps, len(seeds)))
    ci = rng.integers(len(scen), size=(reps, len(scen)))
    counts = draw_counts(ci, len(scen))
    where = {s: i for i, s in enumerate(scen)}
    per = {m: np.full((reps, len(seeds)), np.nan) for m in (*_MEANS, *_MEDIANS)}
    for j, s in enumerate(seeds):
        g = legs[legs["seed"] == s]
        idx = g["scenario"].map(where).to_numpy()
        w = counts[:, idx]  # (reps, legs): each leg's weight is its scenario's count in the resample
        total = w.sum(axis=1)
        fin = g["finished"].to_numpy(dtype=bool)
        cols = {"finished": 100.0 * fin, "collision_steps": g["collision_steps"].to_numpy(dtype=np.float64),
                "barn": barn_score(fin, g["n_steps"], g["optimal_m"])}
        with np.errstate(invalid="ignore", divide="ignore"):
            for m, c in _MEANS.items():
                per[m][:, j] = (w @ cols[c]) / total
        for m, c in _MEDIANS.items():
            per[m][:, j] = weighted_median(g[c].to_numpy(dtype=np.float64)[fin], w[:, fin])
    pick = np.arange(reps)[:, None]
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a resample where no seed finished a leg: nan
            return {m: np.nanmedian(v[pick, si], axis=1) for m, v in per.items()}


def pareto_front(table: pd.DataFrame) -> np.ndarray:
    """Which rows are on the front: none other has fewer or equal median steps, lower or equal average
    impassability and at least as many legs finished, and is better in one of them. A row without a finished leg
    is on no front."""
    s, a, f = (table[c].to_numpy(dtype=np.float64) for c in ("steps", "avg_impass_pct", "legs_finished_pct"))
    ok = np.isfinite(s) & np.isfinite(a)
    front = np.zeros(len(table), dtype=bool)
    for i in np.flatnonzero(ok):
        dominated = ok & (s <= s[i]) & (a <= a[i]) & (f >= f[i]) & ((s < s[i]) | (a < a[i]) | (f > f[i]))
        front[i] = not dominated.any()
    return front


def dominates(summary_table: pd.DataFrame, a: str, b: str, kind: str) -> bool | None:
    """Whether method ``a`` Pareto-dominates ``b`` on ``kind`` (notebook 08's target), judged on intervals: ``a``'s
    legs finished at least ``b``'s, its average and peak impassability and collision steps per leg at most
    ``b``'s and its median steps below — True where every interval of ``a`` lies on the claimed side of ``b``'s
    median, False where one lies wholly on the other side, None (cannot judge) otherwise or without intervals."""
    t = summary_table.set_index(["method", "kind"])
    if (a, kind) not in t.index or (b, kind) not in t.index:
        return None
    ra, rb = t.loc[(a, kind)], t.loc[(b, kind)]
    return verdicts.all_of(verdicts.judge(ra[f"{m}_ci_low"], ra[f"{m}_ci_high"], rb[m], op) for m, op in (
        ("legs_finished_pct", ">="), ("avg_impass_pct", "<="), ("max_impass_pct", "<="),
        ("collision_steps_per_leg", "<="), ("steps", "<")))


def display_table(summary_table: pd.DataFrame) -> pd.DataFrame:
    """:func:`summary` as a reader's table: per method and kind each metric as ``median [low-high]``, the Pareto
    front as yes/no (compute per step, a measurement, is left out)."""
    fmt = {"legs_finished_pct": 1, "steps": 0, "avg_impass_pct": 1, "max_impass_pct": 1,
           "collision_steps_per_leg": 1, "barn_score": 3}
    out = summary_table[["method", "kind", "seeds"]].copy()
    for m, d in fmt.items():
        out[m] = [f"{v:.{d}f} [{lo:.{d}f}-{hi:.{d}f}]" if np.isfinite(lo) else (f"{v:.{d}f}" if np.isfinite(v) else "")
                  for v, lo, hi in zip(summary_table[m], summary_table[f"{m}_ci_low"], summary_table[f"{m}_ci_high"],
                                       strict=True)]
    out["pareto"] = np.where(summary_table["pareto"], "yes", "")
    return out


def fallback_sweep(rows: pd.DataFrame) -> pd.DataFrame:
    """What the fallback switch's threshold trades, per path agent, seed and candidate threshold over the validation
    legs of its fallback table (its rows, :func:`vinepaper.experiments.runtables.collect` of ``"fallback"``): legs
    finished (%), collision steps per leg and the share of all their steps the tracker drove (%), named
    as the benchmark's tables name the controller (``method``); ``chosen`` marks the threshold its benchmark rows
    were driven at (the one the validation legs chose)."""
    keys = ["profile", "algo", "seed"]
    cols = ["method", *keys, "threshold", "legs_finished_pct", "collision_steps_per_leg", "tracker_pct", "chosen"]
    val = rows[rows["table"] == "validation"] if len(rows) else rows
    if val.empty:
        return pd.DataFrame(columns=cols)
    val = val.assign(finished=val["finished"].fillna(False).astype(bool),
                     tracker_steps=val["tracker_pct"] * val["n_steps"] / 100.0)  # a leg's steps the tracker drove
    out = val.groupby([*keys, "threshold"], sort=True).agg(
        legs_finished_pct=("finished", lambda f: 100.0 * f.mean()), collision_steps_per_leg=("collision_steps", "mean"),
        tracker_steps=("tracker_steps", "sum"), n_steps=("n_steps", "sum")).reset_index()
    out["tracker_pct"] = 100.0 * out["tracker_steps"] / out["n_steps"].clip(lower=1)
    driven = rows[rows["table"] == "benchmark"].groupby(keys)["threshold"].first().to_dict()
    out["chosen"] = [driven.get(tuple(k)) == th for k, th in zip(out[keys].itertuples(index=False, name=None),
                                                                  out["threshold"], strict=True)]
    out["method"] = [fallback_name(a, p) for a, p in zip(out["algo"], out["profile"], strict=True)]
    return out[cols]
