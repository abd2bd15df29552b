"""Learning on the training routes and the training campaign (notebook 06 and the site): reward against the
episode budget, the periodic training-route evaluations, their summary (the best value is the selection score that
chose the published checkpoint, not a measure of performance), and every committed run's budget and wall time.
Functions of the files training writes (``episodes.csv``, ``eval.csv``, ``summary.json``). Pure pandas; no torch."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vinepaper.analysis.runs import _pairs, read_episodes, run_path, seed_sets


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


def fresh_table(learned, fresh):
    """Per agent and seed: the selection score (:func:`training_success_table`'s ``best_success``) beside the
    published policy's success on fresh training-route episodes (``fresh``: the rows of
    :mod:`vinepaper.experiments.fresh`, episodes that played no part in choosing it), with the successes, the
    episodes and a 95 % Wilson interval."""
    import pandas as pd

    from vinepaper.analysis.stats import wilson_interval

    best = {(a, int(s)): b for a, s, b in zip(learned["algo"], learned["seed"], learned["best_success"], strict=True)}
    rows = []
    for (algo, seed), g in fresh.groupby(["algo", "seed"], sort=False):
        k, n = int(g["success"].sum()), len(g)
        lo, hi = wilson_interval(k, n)
        sel = best.get((algo, int(seed)), np.nan)
        rows.append({"algo": algo, "seed": int(seed), "selection_score_pct": round(100 * sel, 1),
                     "fresh_success_pct": round(100 * k / n, 1), "fresh_successes": k, "fresh_episodes": n,
                     "fresh_ci_low": round(100 * lo, 1), "fresh_ci_high": round(100 * hi, 1)})
    return pd.DataFrame(rows)


def fresh_summary(per_seed):
    """Per agent over its seeds (:func:`fresh_table`): the median selection score, the median fresh success and
    the pooled one with its Wilson interval, and how many seeds' fresh success fell below their selection
    score (the selection's optimism, seed by seed)."""
    import pandas as pd

    from vinepaper.analysis.plotting import agent_label
    from vinepaper.analysis.stats import wilson_interval

    rows = []
    for algo, g in per_seed.groupby("algo", sort=False):
        k, n = int(g["fresh_successes"].sum()), int(g["fresh_episodes"].sum())
        lo, hi = wilson_interval(k, n)
        rows.append({"agent": agent_label(algo), "seeds": len(g),
                     "selection score (median)": f"{g['selection_score_pct'].median():.1f} %",
                     "fresh success (median)": f"{g['fresh_success_pct'].median():.1f} %",
                     "fresh success (pooled, 95 % CI)": f"{100 * k / n:.1f} % [{100 * lo:.1f}-{100 * hi:.1f}]",
                     "seeds below their selection score": int((g["fresh_success_pct"] < g["selection_score_pct"])
                                                              .sum())})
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
    profiles = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    for rid in (r for d in profiles for r in paths.RunId.runs(d)):
        run = root / rid.profile / rid.name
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
