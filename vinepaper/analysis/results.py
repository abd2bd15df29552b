"""From all runs of a profile to the paper's Table 1, its figures' data and the score matrix (notebook 06).

Everything here is a function of files the pipeline wrote: each run's ``evaluation.json`` and traces
(:mod:`vinepaper.sim.trace`), its ``episodes.csv`` and ``eval.csv`` (written by training), and the baselines
table of notebook 03. It never imports the training or evaluation code. Plots live in
:mod:`vinepaper.analysis.plotting`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vinepaper import vocabulary
from vinepaper.analysis import stats
from vinepaper.analysis.paper import CLAIMS, paper_entry, paper_value
from vinepaper.analysis.plotting import agent_label
from vinepaper.io import atomic_write
from vinepaper.sim.robot import TORQUE_FIELDS
from vinepaper.sim.trace import load_results

AGENTS = ("sac", "td3", "ppo")  # the paper's order
PAPER_AGENTS = frozenset(AGENTS)
METRIC_LABELS = {"path_length_m": "path (m)", "avg_impassability_pct": "avg impass. (%)",
                 "max_impassability_pct": "max impass. (%)", "n_steps": "steps"}


def run_name(algo: str, seed: int) -> str:
    from vinepaper.paths import RunId

    return RunId("", algo, seed).name


def split_agent(agent: str) -> tuple[str, str | None]:
    """``"ppo@paper"`` -> ``("ppo", "paper")``: an agent of another profile's committed runs, shown beside this
    profile's (Table 1's "PPO (paper protocol)"); ``"ppo"`` -> ``("ppo", None)``."""
    algo, _, profile = agent.partition("@")
    return algo, (profile or None)


def run_path(root, agent: str, seed: int) -> Path:
    """The run directory of ``agent``'s ``seed``: ``root/<algo>-seed<seed>/``, or for ``"<algo>@<profile>"`` the
    committed ``pretrained/<profile>/<algo>-seed<seed>/``."""
    from vinepaper import paths

    algo, profile = split_agent(agent)
    return (paths.PRETRAINED / profile if profile else Path(root)) / run_name(algo, seed)


def read_episodes(run):
    """The episode log of a run (``episodes.csv``: one row per finished training episode) as a DataFrame;
    a committed pretrained run keeps it as ``episodes.csv.gz``."""
    import pandas as pd

    run = Path(run)
    path = run / "episodes.csv"
    return pd.read_csv(path if path.exists() or not (run / "episodes.csv.gz").exists() else run / "episodes.csv.gz")


#: Every agent notebook 06 knows, in the order of its tables: the paper's three, the TD3 variant, the ablations
#: (:data:`vinepaper.vocabulary.ALGOS`).
KNOWN_ALGOS = vocabulary.ALGOS


def evaluated(root, agent: str) -> list[int]:
    """The seeds of ``agent`` with an ``evaluation.json`` under ``root`` (``<algo>-seed<seed>/``; for
    ``"<algo>@<profile>"`` under ``pretrained/<profile>/``), sorted."""
    import re

    algo, _ = split_agent(agent)
    root = run_path(root, agent, 0).parent
    pat = re.compile(rf"^{re.escape(algo)}-seed(\d+)$")
    return sorted(int(m.group(1)) for d in (root.iterdir() if root.is_dir() else ())
                  if (m := pat.match(d.name)) and (d / "evaluation.json").exists())


def discover(profile: str, runs_dir=None, algos=None, seeds=None):
    """Where notebook 06 reads its runs, and which: ``(root, {algo: [seeds]}, note)``.

    With ``runs_dir`` given, its ``<profile>/`` folder. Without, ``runs/<profile>/`` when it holds any evaluated
    run (04 and 05 run with their defaults put one there), else the committed ``pretrained/<profile>/``. ``algos``
    None: every known agent with an evaluated seed there. ``seeds`` None: each agent's evaluated seeds; a list
    or ``{algo: [...]}``: exactly those (a missing one is an error in :func:`collect`).

    :raises FileNotFoundError: nothing evaluated for ``profile`` anywhere (naming where it looked, and the fix).
    """
    from vinepaper import paths

    if runs_dir is not None:
        roots = [Path(runs_dir).expanduser() / profile]
    else:
        roots = [paths.RUNS / profile, paths.PRETRAINED / profile]
    found = None
    for root in roots:
        have = {a: evaluated(root, a) for a in (algos or KNOWN_ALGOS)}
        if any(have.values()):
            found = root, have
            break
    if found is None:
        raise FileNotFoundError(
            f"no evaluated runs of profile {profile!r} in {' or '.join(str(r) for r in roots)}: run notebooks 04 and "
            f"05 (or `vinepaper results --profile {profile}`), or pick a profile with committed runs (quick)")
    root, have = found
    algos = list(algos) if algos is not None else [a for a in KNOWN_ALGOS if have[a]]
    seed_map = seed_sets(algos, seeds) if seeds is not None else {a: have[a] for a in algos}
    where = "committed pretrained runs" if root == paths.PRETRAINED / profile else "runs"
    note = f"{where} in {root}: " + ", ".join(f"{a} seeds {seed_map[a]}" for a in algos)
    return root, seed_map, note


def seed_sets(algos, seeds) -> dict[str, list[int]]:
    """``{algo: [seeds]}`` from one list for every agent or a dict per agent (missing agents: error)."""
    if isinstance(seeds, dict):
        missing = [a for a in algos if a not in seeds]
        if missing:
            raise ValueError(f"no seeds given for {', '.join(missing)}")
        return {a: [int(s) for s in seeds[a]] for a in algos}
    return {a: [int(s) for s in seeds] for a in algos}


def _pairs(algos, seeds):
    sets = seed_sets(algos, seeds)
    return [(a, s) for a in algos for s in sets[a]]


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

    Numeric columns ``<algo>_median``, ``<algo>_q25``, ``<algo>_q75``, ``<algo>_n`` (seeds counted),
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
                k, n = len(counted), len(sub)
                text = "-" if np.isnan(med) else f"{med:.2f} [{q25:.2f}-{q75:.2f}]"
                if finished_only and k == 0 and n:
                    text = f"not finished (0/{n})"
                elif finished_only and k < n:
                    text += f" ({k}/{n} finished)"
                row.update({f"{algo}_median": med, f"{algo}_q25": q25, f"{algo}_q75": q75, f"{algo}_n": k,
                            f"{algo}_seeds": n, algo: text})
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
def training_curves(runs_root, algos, seeds, *, budgets: dict | None = None, n_bins: int = 100):
    """Fig. 6's data: each run's training return against percent of its algorithm's episode budget, binned
    into ``n_bins`` equal shares; then the mean and spread over seeds.

    :param budgets: ``{algo: episodes}``; a run's own episode count where absent (so 100 % is where it stopped).
    :return: DataFrame ``algo, seed, pct, return`` (bin centres) and ``algo, pct, mean, lo, hi`` (min/max).
    """
    import pandas as pd

    logs = {(a, s): read_episodes(run_path(runs_root, a, s)) for a, s in _pairs(algos, seeds)}
    # never more bins than the shortest run has episodes (else a curve is mostly empty bins)
    n_bins = max(1, min([n_bins, *(len(ep) for ep in logs.values())]))
    per, agg = [], []
    for algo in algos:
        curves = []
        for seed in seed_sets(algos, seeds)[algo]:
            ep = logs[(algo, seed)]
            n = (budgets or {}).get(algo) or len(ep)
            pct = 100.0 * (ep["episode"].to_numpy() + 1) / n
            bins = np.clip(np.ceil(pct / (100.0 / n_bins)).astype(int) - 1, 0, n_bins - 1)
            sums = np.bincount(bins, weights=ep["return"].to_numpy(), minlength=n_bins)
            counts = np.bincount(bins, minlength=n_bins)
            with np.errstate(invalid="ignore", divide="ignore"):
                curve = np.where(counts > 0, sums / counts, np.nan)
            centres = (np.arange(n_bins) + 0.5) * 100.0 / n_bins
            curves.append(curve)
            per += [{"algo": algo, "seed": seed, "pct": c, "return": v} for c, v in zip(centres, curve, strict=True)]
        arr = np.array(curves)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, lo, hi = np.nanmean(arr, 0), np.nanmin(arr, 0), np.nanmax(arr, 0)
        agg += [{"algo": algo, "pct": c, "mean": m, "lo": a, "hi": b}
                for c, m, a, b in zip(centres, mean, lo, hi, strict=True)]
    return pd.DataFrame(per), pd.DataFrame(agg)


# ------------------------------------------------------------------------------------- speed vs terrain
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



# ------------------------------------------------------------------------------------------------ findings
@dataclass(frozen=True)
class Finding:
    """One of the paper's claims (:data:`vinepaper.analysis.paper.CLAIMS`) checked on this reproduction.

    :param holds: True or False, or None where it cannot be judged (a value it rests on is missing).
    :param values: the numbers it was judged on, by name (e.g. ``{"S1 SAC": 23.7, "S1 W-A*": 28.2}``).
    """

    id: str
    holds: bool | None
    detail: str
    values: dict = field(default_factory=dict)
    #: parts of the claim that could not be judged (an agent with no finished run, say)
    unjudged: tuple = ()

    @property
    def claim(self) -> str:
        return CLAIMS[self.id][0]

    @property
    def paper(self) -> str:
        return CLAIMS[self.id][1]

    @property
    def status(self) -> str:
        """One of :data:`STATUSES`: ``holds``; ``partial`` (holds where it can be judged, some part cannot be);
        ``does not hold``; ``cannot judge``."""
        if self.holds is None:
            return "cannot judge"
        if not self.holds:
            return "does not hold"
        return "partial" if self.unjudged else "holds"

    def row(self) -> dict:
        return {"claim": self.claim, "paper": self.paper, "status": self.status, "detail": self.detail}


#: The four verdicts a finding can have.
STATUSES = ("holds", "partial", "does not hold", "cannot judge")


def _finding(claim_id: str, holds, detail: str, values: dict, unjudged=()) -> Finding:
    """``holds`` becomes None (cannot be checked) when it is None or any value it rests on is NaN."""
    ok = None if holds is None or any(np.isnan(v) for v in values.values()) else bool(holds)
    return Finding(claim_id, ok, detail, values, tuple(unjudged))


def _cell(t1, scenario, metric, column) -> float:
    r = t1[(t1["scenario"] == scenario) & (t1["metric"] == metric)]
    return float(r[column].iloc[0]) if len(r) else np.nan


def _pct(v) -> str:
    return f"{v:.1f} %" if np.isfinite(v) else "no finished run"


def _versus_wastar(claim_id, t1, algos, metric, better, unit, fmt) -> Finding:
    """A claim "every agent vs W-A*", judged on the agents that finished; the others are named."""
    scen = sorted(t1["scenario"].unique())
    vals = [(s, a, _cell(t1, s, metric, f"{a}_median"), _cell(t1, s, metric, "weighted_astar"))
            for s in scen for a in algos]
    judged = [v for v in vals if np.isfinite(v[2])]
    missing = sorted({f"S{s} {a.upper()}" for s, a, m, _ in vals if not np.isfinite(m)})
    detail = "; ".join(f"S{s} {a.upper()} {m:{fmt}} vs {b:{fmt}} {unit}" for s, a, m, b in judged)
    if missing:
        detail += f" (no finished run, not judged: {', '.join(missing)})"
    values = {}
    for s, a, m, b in judged:
        values[f"S{s} {a.upper()}"] = m
        values[f"S{s} W-A*"] = b
    return _finding(claim_id, all(better(m, b) for *_, m, b in judged) if judged else None, detail, values,
                    unjudged=missing)


def claim_paths_shorter_than_wastar(t1, algos=AGENTS, **_) -> Finding:
    return _versus_wastar("paths_shorter_than_wastar", t1, algos, "path_length_m", lambda m, b: m < b, "m", ".2f")


def claim_peaks_above_wastar(t1, algos=AGENTS, **_) -> Finding:
    return _versus_wastar("peaks_above_wastar", t1, algos, "max_impassability_pct", lambda m, b: m > b, "%", ".1f")


def claim_safety_reversal(t1, algos=AGENTS, **_) -> Finding | None:
    scen = sorted(t1["scenario"].unique())
    if not {"sac", "td3"} <= set(algos) or len(scen) < 2:
        return None
    s1, s2 = scen[0], scen[1]
    m = {(s, a): _cell(t1, s, "avg_impassability_pct", f"{a}_median") for s in (s1, s2) for a in ("sac", "td3")}
    return _finding("safety_reversal", m[(s1, "sac")] < m[(s1, "td3")] and m[(s2, "sac")] > m[(s2, "td3")],
                    "; ".join(f"S{s} SAC {_pct(m[(s, 'sac')])} vs TD3 {_pct(m[(s, 'td3')])}" for s in (s1, s2)),
                    {f"S{s} {a.upper()}": v for (s, a), v in m.items()})


def claim_ppo_in_the_middle(t1, algos=AGENTS, **_) -> Finding | None:
    if len(algos) != 3 or "ppo" not in algos:
        return None
    scen = sorted(t1["scenario"].unique())
    values, middle = {}, []
    for s in scen:
        for metric in stats.METRICS:
            v = {a: _cell(t1, s, metric, f"{a}_median") for a in algos}
            values.update({f"S{s} {metric} {a.upper()}": x for a, x in v.items()})
            middle.append(sorted(algos, key=lambda a: v[a])[1] == "ppo")
    lacking = sorted({a.upper() for s in scen for a in algos
                      if not np.isfinite(_cell(t1, s, "path_length_m", f"{a}_median"))})
    detail = (f"{', '.join(lacking)} finished no run: no ranking" if lacking else
              f"PPO in the middle on {sum(middle)} of {len(middle)} (scenario, metric) cells")
    return _finding("ppo_in_the_middle", all(middle), detail, values)


def claim_ppo_fewest_steps(t1, algos=AGENTS, steps=None, **_) -> Finding | None:
    if steps is None or not {"ppo", "sac", "td3"} <= set(algos):
        return None
    scen = sorted(t1["scenario"].unique())
    col = "median_steps_finished" if "median_steps_finished" in steps else "median_steps"
    st = {(r["algo"], r["scenario"]): r[col] for r in steps.to_dict("records")}
    vals = [(s, a, st.get((a, s), np.nan)) for s in scen for a in ("ppo", "sac", "td3")]
    missing = [f"S{s} {a.upper()}" for s, a, v in vals if not np.isfinite(v)]
    judged = [(s, {a: v for s_, a, v in vals if s_ == s and np.isfinite(v)}) for s in scen]
    detail = "; ".join(f"S{s} " + ", ".join(f"{a.upper()} {v:.0f}" for a, v in d.items()) for s, d in judged)
    if missing:
        detail += f" (no finished run, not judged: {', '.join(missing)})"
    comparable = all("ppo" in d and len(d) > 1 for _, d in judged)
    holds = all(d["ppo"] < min(v for a, v in d.items() if a != "ppo") for _, d in judged) if comparable else None
    return _finding("ppo_fewest_steps", holds, detail,
                    {f"S{s} {a.upper()}": v for s, d in judged for a, v in d.items()})


def claim_speed_follows_terrain(t1, algos=AGENTS, speed=None, **_) -> Finding | None:
    if speed is None or not len(speed):
        return None
    pos = int((speed["r_zero_lag"] > 0).sum())
    return _finding("speed_follows_terrain", pos > len(speed) / 2, f"{pos} of {len(speed)} rollouts",
                    {"positive": float(pos), "rollouts": float(len(speed))})


#: One checker per claim of :data:`vinepaper.analysis.paper.CLAIMS`, in the paper's order.
CHECKS = {
    "paths_shorter_than_wastar": claim_paths_shorter_than_wastar,
    "peaks_above_wastar": claim_peaks_above_wastar,
    "safety_reversal": claim_safety_reversal,
    "ppo_in_the_middle": claim_ppo_in_the_middle,
    "ppo_fewest_steps": claim_ppo_fewest_steps,
    "speed_follows_terrain": claim_speed_follows_terrain,
}


def check_claims(t1, steps=None, speed=None, algos=AGENTS) -> dict[str, Finding]:
    """The paper's claims (Sec. 5) checked on this reproduction's Table 1, by claim id; a claim that needs an
    input not given (the step counts, the speed summary, SAC and TD3 both) is left out.

    Claims about every agent against W-A* are judged on the agents with a finished run (a median in ``t1``) and
    name the others in ``detail``; rankings and pairwise claims that need a missing median have ``holds`` None.

    :param t1: :func:`table1`; :param steps: :func:`success_table`; :param speed: :func:`speed_terrain_summary`.
    """
    out = {}
    for cid, check in CHECKS.items():
        f = check(t1, algos=algos, steps=steps, speed=speed)
        if f is not None:
            out[cid] = f
    return out


def stand_in(t1, steps=None, variant: str = "td3_bc", role: str = "td3"):
    """``(t1, steps)`` with ``variant``'s results under ``role``'s name (its own dropped), so that the paper's
    claims about ``role`` can be judged on vinepaper's variant: the paper's TD3 claims on ``td3_bc``, whose
    departures from the paper's TD3 are stated in docs/model.md. The paper's published columns stay."""
    own = [c for c in t1.columns if c == role or (c.startswith(f"{role}_") and not c.startswith(f"{variant}"))]
    t = t1.drop(columns=own)
    t = t.rename(columns={c: role + c[len(variant):] for c in t.columns if c == variant or c.startswith(f"{variant}_")})
    if steps is not None:
        steps = steps[steps["algo"] != role].replace({"algo": {variant: role}})
    return t, steps


def findings(t1, steps=None, speed=None, algos=AGENTS) -> list[dict]:
    """:func:`check_claims` as table rows ``{"claim", "paper", "status", "detail"}`` (``figures/findings.md``;
    ``status`` one of :data:`STATUSES`)."""
    return [f.row() for f in check_claims(t1, steps, speed, algos).values()]


def eval_curves(runs_root, algos, seeds):
    """Every periodic deterministic evaluation on the training routes: ``algo, seed, timesteps, episodes,
    success_rate, mean_return`` (from each run's ``eval.csv``)."""
    import pandas as pd

    frames = []
    for algo, seed in _pairs(algos, seeds):
        ev = pd.read_csv(run_path(runs_root, algo, seed) / "eval.csv").drop_duplicates("timesteps")
        frames.append(ev.assign(algo=algo, seed=seed))
    return pd.concat(frames, ignore_index=True)


def training_success_table(curves):
    """Per agent and seed: the last and best training-route success rate and when the best was first reached."""
    import pandas as pd

    rows = []
    for (algo, seed), sub in curves.groupby(["algo", "seed"], sort=False):
        sub = sub.sort_values("timesteps")
        best = sub.loc[sub["success_rate"].idxmax()]
        rows.append({"algo": algo, "seed": int(seed), "timesteps": int(sub["timesteps"].iloc[-1]),
                     "episodes": int(sub["episodes"].iloc[-1]), "final_success": float(sub["success_rate"].iloc[-1]),
                     "best_success": float(best["success_rate"]), "best_at_timesteps": int(best["timesteps"])})
    return pd.DataFrame(rows)


def _span(values, fmt: str) -> str:
    lo, hi = format(float(np.min(values)), fmt), format(float(np.max(values)), fmt)
    return lo if lo == hi else f"{lo}–{hi}"


def learning_summary(learned):
    """Per agent, over its seeds (:func:`training_success_table`): the budget, the median and range of the
    selection score (the best periodic training-route success: it chose the published checkpoint on these very
    episodes, so it is biased upward and is no estimate of performance) and of the final training-route success,
    and how many seeds ended below their selection score. What docs/results.md quotes."""
    import pandas as pd

    from vinepaper.analysis.plotting import agent_label

    rows = []
    for algo, g in learned.groupby("algo", sort=False):
        rows.append({"agent": agent_label(algo), "seeds": len(g),
                     "env steps": _span(g["timesteps"] / 1e6, ".2f") + " M",
                     "selection score (median)": f"{100 * g['best_success'].median():.1f} %",
                     "selection score (range)": _span(100 * g["best_success"], ".0f") + " %",
                     "final success (median)": f"{100 * g['final_success'].median():.1f} %",
                     "final (range)": _span(100 * g["final_success"], ".0f") + " %",
                     "seeds ending below their selection score": int((g["final_success"] < g["best_success"]).sum())})
    return pd.DataFrame(rows)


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


def campaign_table(root=None):
    """Every committed training run (``pretrained/<profile>/<algo>-seed<N>/``, every profile): its budget, the wall
    time its summary records (the last stretch only where a run was resumed), episodes, the training-route
    success it ended with and its best (``eval.csv``), and whether it has a test evaluation. The site's campaign
    page; nothing in it is typed."""
    import json

    import pandas as pd

    from vinepaper import paths

    root = Path(root or paths.PRETRAINED)
    rows = []
    for run in sorted(root.glob("*/*-seed*")):
        try:
            rid = paths.RunId.of(run)
        except ValueError:  # not a run
            continue
        algo, seed = rid.algo, str(rid.seed)
        if not (run / "summary.json").exists():
            continue
        try:
            summary = json.loads((run / "summary.json").read_text())
            ev = pd.read_csv(run / "eval.csv") if (run / "eval.csv").exists() else None
        except (OSError, ValueError):
            continue
        rows.append({"profile": run.parent.name, "algo": algo, "seed": int(seed),
                     "env steps": int(summary.get("timesteps", 0)), "episodes": int(summary.get("episodes", 0)),
                     "wall s (recorded)": round(float(summary.get("wall_s_this_session", float("nan")))),
                     "final success": None if ev is None or ev.empty else float(ev["success_rate"].iloc[-1]),
                     "best success": None if ev is None or ev.empty else float(ev["success_rate"].max()),
                     "evaluated": (run / "evaluation.json").exists(),
                     "leg table": (run / "benchmark.csv.gz").exists()})
    return pd.DataFrame(rows)
