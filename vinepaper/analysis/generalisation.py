"""Tables of the scenario benchmark (notebook 07): legs finished with bootstrap intervals over scenarios and seeds,
metrics against weighted A*, the hybrid's k sweep and its choice on validation (the claims judged on them are in
:mod:`vinepaper.analysis.benchmarkclaims`). Inputs are leg tables: one row per
driven leg (:data:`LEG_COLUMNS`) with the grouping columns ``algo``, ``seed``, ``profile``, ``controller`` and
``k_m``. Pure pandas/numpy; no torch.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vinepaper import vocabulary
from vinepaper.analysis.plotting import agent_label

KIND_LABELS = {"aerial": "aerial benchmark", "synthetic": "synthetic benchmark", "test": "the paper's two tests"}
LEG_COLUMNS = ("scenario", "kind", "leg", "leg_kind", "finished", "end_reason", "failure", "path_length_m",
               "avg_impassability_pct", "max_impassability_pct", "n_steps", "collision_steps", "plan_ms",
               "inference_ms", "n_waypoints")
TARGET_PCT = 90.0  # [%] the target for the best general agent, aerial and synthetic legs


POOL_PROFILES = vocabulary.POOL_PROFILES  #: whose agents train on the general pool (not the paper's protocol)


def agent_name(algo: str, profile: str) -> str:
    """``"PPO"`` for the committed paper-protocol (quick) agents, ``"PPO [general]"`` for the general profile's
    (and ``"PPO [smoke]"`` etc. for any other profile, so two profiles never share a label)."""
    label = agent_label(algo)
    return label if profile == "quick" else f"{label} [{profile}]"


def split_boxes(segments, tests, bench) -> tuple[dict, dict]:
    """The boxes of Fig. 1 with the benchmark (notebook 07): ``({label: (row0, col0, rows, cols)}, {label: colour})``
    of the training segments (``"train <name>"``, blue), the test crops (``"test <name>"``, red) and the aerial
    benchmark crops (``bench``'s of kind ``"aerial"``, labelled by their number, orange), each a map crop with an
    ``offset`` and a ``shape`` on the full map (:func:`vinepaper.analysis.plotting.mark_segments` draws them)."""
    boxes = {f"train {s.name}": (*s.map.offset, *s.map.shape) for s in segments}
    boxes.update({f"test {t.name}": (*t.map.offset, *t.map.shape) for t in tests})
    colors = {k: "C0" if k.startswith("train") else "C3" for k in boxes}
    for s in bench:
        if s.kind == "aerial":
            boxes[s.name.replace("aerial-", "")] = (*s.map.offset, *s.map.shape)
            colors[s.name.replace("aerial-", "")] = "orange"
    return boxes, colors


def scenario_table(legs) -> pd.DataFrame:  # noqa: F821
    """Per (group, scenario): legs finished, success (every leg finished) and summed/peak metrics, from a
    leg table (a DataFrame of :func:`leg_rows` rows with any grouping columns such as agent, seed, controller)."""
    legs = pd.DataFrame(legs)
    keys = [c for c in legs.columns if c not in LEG_COLUMNS or c in ("scenario", "kind")]
    g = legs.groupby(keys, sort=False, dropna=False)
    out = g.agg(legs=("finished", "size"), legs_finished=("finished", "sum"),
                path_length_m=("path_length_m", "sum"), avg_impassability_pct=("avg_impassability_pct", "mean"),
                max_impassability_pct=("max_impassability_pct", "max"), n_steps=("n_steps", "sum"),
                collision_steps=("collision_steps", "sum"), plan_ms=("plan_ms", "sum"),
                inference_ms=("inference_ms", "sum")).reset_index()
    out["success"] = out["legs_finished"] == out["legs"]
    return out


def _cells(t, seeds, scen) -> tuple[np.ndarray, np.ndarray]:
    """``(finished, legs)``, each ``(seeds, scenarios)``: the legs of ``t`` per (seed, scenario) cell."""
    cell = t.groupby(["seed", "scenario"])["finished"].agg(["sum", "size"])
    fin = cell["sum"].unstack().reindex(index=seeds, columns=scen).to_numpy(dtype=float)
    tot = cell["size"].unstack().reindex(index=seeds, columns=scen).to_numpy(dtype=float)
    return np.nan_to_num(fin), np.nan_to_num(tot)


def _resamples(n_seeds: int, n_scen: int, reps: int, seed: int):
    rng = np.random.default_rng(seed)
    return rng.integers(n_seeds, size=(reps, n_seeds)), rng.integers(n_scen, size=(reps, n_scen))


def _pct(fin, tot, si, ci) -> np.ndarray:
    f = fin[si[:, :, None], ci[:, None, :]].sum(axis=(1, 2))
    n = tot[si[:, :, None], ci[:, None, :]].sum(axis=(1, 2))
    return 100.0 * f / np.maximum(n, 1)


def legs_finished_ci(table, *, reps: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """Share of legs finished [%] with a bootstrap interval over scenarios and seeds.

    ``table``: leg rows of one agent and controller with ``scenario``, ``seed`` and ``finished``. Each resample
    draws scenarios with replacement and, independently, seeds with replacement, and pools the chosen
    (seed, scenario) cells' legs; the interval is the resamples' central ``level`` share.
    """
    t = pd.DataFrame(table)
    if "seed" not in t:
        t = t.assign(seed=0)
    seeds, scen = sorted(t["seed"].unique()), sorted(t["scenario"].unique())
    fin, tot = _cells(t, seeds, scen)
    point = 100.0 * fin.sum() / tot.sum()
    boot = _pct(fin, tot, *_resamples(len(seeds), len(scen), reps, seed))
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(point), float(lo), float(hi)


def legs_finished_difference_ci(a, b, *, reps: int = 2000, seed: int = 0,
                                level: float = 0.95) -> tuple[float, float, float]:
    """Legs finished by ``a`` minus by ``b`` [percentage points], with a paired bootstrap interval: ``a`` and ``b``
    are leg rows of two controllers on the same (seed, scenario) cells, and each resample draws the same
    scenarios and seeds for both (as :func:`legs_finished_ci` draws them), so what the cells share cancels."""
    a, b = pd.DataFrame(a), pd.DataFrame(b)
    seeds = sorted(set(a["seed"]) & set(b["seed"]))
    scen = sorted(set(a["scenario"]) & set(b["scenario"]))
    if not seeds or not scen:
        return (float("nan"),) * 3
    (fa, ta), (fb, tb) = _cells(a, seeds, scen), _cells(b, seeds, scen)
    si, ci = _resamples(len(seeds), len(scen), reps, seed)
    boot = _pct(fa, ta, si, ci) - _pct(fb, tb, si, ci)
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(100.0 * fa.sum() / ta.sum() - 100.0 * fb.sum() / tb.sum()), float(lo), float(hi)


def legs_finished_table(legs, *, reps: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Legs finished [%] with 95 % bootstrap intervals per (agent, controller, k, kind)."""
    legs = pd.DataFrame(legs)
    rows = []
    keys = ["profile", "algo", "controller", "k_m", "kind"]
    for key, g in legs.groupby(keys, sort=False, dropna=False):
        point, lo, hi = legs_finished_ci(g, reps=reps, seed=seed)
        k = dict(zip(keys, key, strict=True))
        rows.append({"agent": agent_name(k["algo"], k["profile"]), **k, "seeds": g["seed"].nunique(),
                     "scenarios": g["scenario"].nunique(), "legs": len(g), "legs_finished_pct": round(point, 1),
                     "ci_low": round(lo, 1), "ci_high": round(hi, 1),
                     "scenarios_succeeded_pct": round(100 * scenario_table(g)["success"].mean(), 1)})
    return pd.DataFrame(rows)


def per_seed_table(legs) -> pd.DataFrame:
    """Legs finished [%] per (agent, seed, kind) on the raw waypoints: where single seeds generalise."""
    legs = pd.DataFrame(legs)
    r = legs[legs["controller"] == "raw"]
    out = r.groupby(["profile", "algo", "seed", "kind"], sort=False)["finished"].mean().mul(100).round(1)
    out = out.reset_index().rename(columns={"finished": "legs_finished_pct"})
    out.insert(0, "agent", [agent_name(a, p) for a, p in zip(out["algo"], out["profile"], strict=True)])
    return out


def against_planner(legs, planners) -> pd.DataFrame:
    """Per (agent, controller, k, kind), over the legs both finished: the median ratio of the driven path length
    to weighted A*'s, and the medians of average and peak impassability beside W-A*'s on the same legs."""
    legs = pd.DataFrame(legs)
    wa = pd.DataFrame(planners)
    wa = wa[wa["planner"] == "weighted_astar"][["scenario", "leg", "path_length_m", "avg_impassability_pct",
                                                 "max_impassability_pct"]]
    m = legs[legs["finished"]].merge(wa, on=["scenario", "leg"], suffixes=("", "_wa"))
    rows = []
    for key, g in m.groupby(["profile", "algo", "controller", "k_m", "kind"], sort=False, dropna=False):
        profile, algo, controller, k, kind = key
        rows.append({"agent": agent_name(algo, profile), "controller": controller, "k_m": k, "kind": kind,
                     "legs_compared": len(g),
                     "path_ratio_to_wa": round(float((g["path_length_m"] / g["path_length_m_wa"]).median()), 3),
                     "avg_impass_pct": round(float(g["avg_impassability_pct"].median()), 2),
                     "avg_impass_pct_wa": round(float(g["avg_impassability_pct_wa"].median()), 2),
                     "max_impass_pct": round(float(g["max_impassability_pct"].median()), 2),
                     "max_impass_pct_wa": round(float(g["max_impassability_pct_wa"].median()), 2),
                     "steps_median": float(g["n_steps"].median())})
    return pd.DataFrame(rows)


def controller_label(controller: str) -> str | None:
    """An agent-free controller's label (``"W-A* + tracker"``, ``"W-A* + MPPI"``), None for an agent's."""
    t = vocabulary.term(controller)
    return t.label if t is not None and t.family == "controller" else None


def controller_table(legs) -> pd.DataFrame:
    """The hybrid against its alternatives, per (agent, controller, k) over the benchmark's legs (not the
    tests): legs finished, medians of path length, average and peak impassability and control steps over
    finished legs, collision steps per leg, and compute per query [ms] (planning + inference)."""
    legs = pd.DataFrame(legs)
    legs = legs[legs["kind"] != "test"]
    rows = []
    for key, g in legs.groupby(["profile", "algo", "controller", "k_m"], sort=False, dropna=False):
        profile, algo, controller, k = key
        f = g[g["finished"]]
        rows.append({"agent": controller_label(controller) or agent_name(algo, profile),
                     "profile": profile, "algo": algo, "controller": controller, "k_m": k,
                     "legs_finished_pct": round(100 * float(g["finished"].mean()), 1),
                     "path_m": round(float(f["path_length_m"].median()), 2) if len(f) else np.nan,
                     "avg_impass_pct": round(float(f["avg_impassability_pct"].median()), 2) if len(f) else np.nan,
                     "max_impass_pct": round(float(f["max_impassability_pct"].median()), 2) if len(f) else np.nan,
                     "steps": float(f["n_steps"].median()) if len(f) else np.nan,
                     "collision_steps_per_leg": round(float(g["collision_steps"].mean()), 2),
                     "plan_ms": round(float(g["plan_ms"].mean()), 3),
                     "inference_ms": round(float(g["inference_ms"].mean()), 3),
                     "compute_ms_per_query": round(float((g["plan_ms"] + g["inference_ms"]).mean()), 3)})
    return pd.DataFrame(rows)


def best_k(table: pd.DataFrame) -> pd.DataFrame:
    """Per agent, the hybrid row with the most legs finished (ties: the larger k, fewer waypoints). On the
    benchmark's own table this is a post-hoc best, not a result: report the benchmark at the ``k`` chosen on
    validation (:func:`choose_k`)."""
    h = table[table["controller"] == "hybrid"].sort_values(["legs_finished_pct", "k_m"], ascending=False)
    return h.groupby("agent", sort=False).head(1)


def choose_k(table) -> pd.DataFrame:
    """Per agent (``profile``, ``algo``), the hybrid's ``k`` that finishes the most validation legs, its seeds
    pooled; a tie goes to the larger ``k`` (fewer waypoints to plan and switch). Columns: ``profile``, ``algo``,
    ``k_m``, ``legs_finished_pct`` (on validation), ``legs``, ``seeds``, ``tied`` (the other ``k`` that finished as
    many, "" when none)."""
    hyb = table[table["controller"] == "hybrid"]
    if hyb.empty:
        raise ValueError("no hybrid legs in the validation table: drive them with vinepaper validate")
    rows = []
    for (profile, algo), g in hyb.groupby(["profile", "algo"], sort=False):
        per_k = g.groupby("k_m").agg(finished=("finished", "sum"), legs=("finished", "size"))
        best = per_k["finished"].max()
        ks = sorted(per_k.index[per_k["finished"] == best], reverse=True)
        k = float(ks[0])
        rows.append({"profile": profile, "algo": algo, "k_m": k,
                     "legs_finished_pct": round(100.0 * best / per_k.loc[k, "legs"], 2),
                     "legs": int(per_k.loc[k, "legs"]), "seeds": int(g["seed"].nunique()),
                     "tied": "/".join(f"{v:g}" for v in ks[1:])})
    return pd.DataFrame(rows, columns=["profile", "algo", "k_m", "legs_finished_pct", "legs", "seeds", "tied"])


def at_chosen_k(controllers, chosen) -> pd.DataFrame:
    """The rows of ``controllers`` (one per agent, controller and ``k``: e.g.
    :func:`vinepaper.analysis.generalisation.controller_table`) for each agent's hybrid at its chosen ``k``
    (:func:`choose_k`), with its other controllers; an agent without a choice keeps no hybrid row."""
    pick = {(p, a): k for p, a, k in zip(chosen["profile"], chosen["algo"], chosen["k_m"], strict=True)}
    is_hybrid = controllers["controller"] == "hybrid"
    keep = [not h or np.isclose(pick.get((p, a), np.nan), k)
            for h, p, a, k in zip(is_hybrid, controllers["profile"], controllers["algo"], controllers["k_m"],
                                  strict=True)]
    return controllers[keep]


def failure_counts(legs) -> pd.DataFrame:
    """Failed legs per agent and failure mode (raw controller)."""
    legs = pd.DataFrame(legs)
    f = legs[(legs["controller"] == "raw") & ~legs["finished"]]
    out = f.assign(agent=[agent_name(a, p) for a, p in zip(f["algo"], f["profile"], strict=True)])
    return out.groupby(["agent", "kind", "failure"]).size().unstack(fill_value=0).reset_index()
