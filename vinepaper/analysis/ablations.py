"""The paper's open questions answered on the scenario benchmark (notebook 07, ``docs/results.md#ablations``): does
the LSTM memory help (recurrent SAC against the same agent with its memory removed; PPO with an LSTM against
PPO), and does the look-ahead safe-speed reward lower the impassability driven through (SAC trained with it
against SAC)?

Each compares two agents' legs on the benchmark's aerial and synthetic scenarios (raw waypoints) by the
difference of a share or a median, with a bootstrap interval that resamples the scenarios (the same for both
agents) and each agent's seeds independently (they are different runs); judged by :mod:`.verdicts`: it holds on a
kind when the interval lies wholly on the claimed side of 0, and a question holds when it holds on both kinds. An
agent with fewer than three seeds is not judged (an interval over two runs means little). "No cost in legs" is
judged with no margin: it holds only where the whole interval of the difference is at or above 0, so two agents
that finish alike read "cannot judge" unless their legs agree in every resample.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vinepaper.analysis import verdicts
from vinepaper.analysis.generalisation import agent_name
from vinepaper.analysis.stats import draw_counts, weighted_median

MIN_SEEDS = 3
KINDS = ("aerial", "synthetic")
#: (question, agent a, agent b, metric, the claim about a - b): agents as (profile, algo); metric "finished" is the
#: share of legs finished [percentage points], another a median over finished legs
QUESTIONS = (
    ("The LSTM memory helps SAC: recurrent SAC finishes more benchmark legs than the same agent with its memory "
     "removed", ("quick", "sac"), ("quick", "sac_nomem"), "finished", ">"),
    ("An LSTM helps PPO: PPO with an LSTM finishes more benchmark legs than PPO", ("quick", "recurrent_ppo"),
     ("quick", "ppo"), "finished", ">"),
    ("The look-ahead safe-speed reward lowers the impassability SAC drives through (median average impassability "
     "over finished legs)", ("quick-safespeed", "sac"), ("quick", "sac"), "avg_impassability_pct", "<"),
    ("The look-ahead safe-speed reward lowers the peak impassability SAC drives through (median peak impassability "
     "over finished legs)", ("quick-safespeed", "sac"), ("quick", "sac"), "max_impassability_pct", "<"),
    ("The look-ahead safe-speed reward costs no legs: SAC trained with it finishes as many benchmark legs as SAC",
     ("quick-safespeed", "sac"), ("quick", "sac"), "finished", ">="),
    ("The look-ahead safe-speed reward costs steps: SAC trained with it takes more control steps per finished leg "
     "than SAC (median)", ("quick-safespeed", "sac"), ("quick", "sac"), "n_steps", ">"),
)


def agents() -> list[tuple[str, str]]:
    """Every ``(profile, algo)`` the questions compare, each once."""
    return list(dict.fromkeys(x for _q, a, b, _m, _op in QUESTIONS for x in (a, b)))


#: The profile the questions are asked of: its agents' committed runs are ``pretrained/<PROFILE>/``.
PROFILE = "quick"


def side_by_side() -> list[str]:
    """The questions' agents as notebook 06 shows them side by side (Table 1's metrics and the training-route
    success of their committed runs, read from ``pretrained/<PROFILE>/``): an agent of :data:`PROFILE` by its
    name, one of another profile as ``"<algo>@<profile>"``; in the vocabulary's order."""
    from vinepaper import vocabulary

    names = [algo if profile == PROFILE else f"{algo}@{profile}" for profile, algo in agents()]
    order = {t.name: i for i, t in enumerate(vocabulary.TERMS)}
    return sorted(names, key=lambda n: order.get(n, len(order)))


def _value(legs: pd.DataFrame, metric: str) -> float:
    if metric == "finished":
        return 100.0 * float(legs["finished"].mean()) if len(legs) else np.nan
    f = legs[legs["finished"].astype(bool)]
    return float(f[metric].median()) if len(f) else np.nan


def _weights(t: pd.DataFrame, scen: list, rng, reps: int, cs: np.ndarray) -> np.ndarray:
    """``(reps, legs)`` bootstrap weights of ``t``'s legs: its seeds drawn with replacement, the scenarios' draws
    ``cs`` shared; a leg's weight is its seed's count times its scenario's."""
    seeds = sorted(t["seed"].unique())
    ws = draw_counts(rng.integers(len(seeds), size=(reps, len(seeds))), len(seeds))
    wc = draw_counts(cs, len(scen))
    s_idx = t["seed"].map({s: i for i, s in enumerate(seeds)}).to_numpy()
    c_idx = t["scenario"].map({c: i for i, c in enumerate(scen)}).to_numpy()
    return ws[:, s_idx] * wc[:, c_idx]


def _boot_value(w: np.ndarray, t: pd.DataFrame, metric: str) -> np.ndarray:
    fin = t["finished"].to_numpy(dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        if metric == "finished":
            return 100.0 * (w @ fin) / w.sum(axis=1)
    return weighted_median(t[metric].to_numpy(dtype=np.float64)[fin], w[:, fin])


def difference_ci(a: pd.DataFrame, b: pd.DataFrame, metric: str = "finished", *, reps: int = 2000, seed: int = 0,
                  level: float = 0.95) -> tuple[float, float, float]:
    """``a``'s value less ``b``'s (legs finished [%] for ``"finished"``, else the median of ``metric`` over finished
    legs, legs pooled over seeds), with a bootstrap interval: the scenarios both drove drawn once per resample for
    both, each agent's seeds drawn independently (seeded: the same interval every time)."""
    scen = sorted(set(a["scenario"]) & set(b["scenario"]))
    if not scen:
        return (np.nan,) * 3
    a, b = a[a["scenario"].isin(scen)], b[b["scenario"].isin(scen)]
    point = _value(a, metric) - _value(b, metric)
    rng = np.random.default_rng(seed)
    cs = rng.integers(len(scen), size=(reps, len(scen)))
    boot = _boot_value(_weights(a, scen, rng, reps, cs), a, metric) - _boot_value(_weights(b, scen, rng, reps, cs), b,
                                                                                 metric)
    if not np.isfinite(boot).any():
        return float(point), np.nan, np.nan
    lo, hi = np.nanquantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(point), float(lo), float(hi)


def answers(legs: pd.DataFrame, *, reps: int = 2000) -> list[verdicts.Claim]:
    """Every question of :data:`QUESTIONS` whose two agents are in ``legs`` (the benchmark's leg rows of every
    profile, with ``profile``, ``algo``, ``seed``, ``controller``), as a
    :class:`~vinepaper.analysis.verdicts.Claim` like the benchmark's claims."""
    raw = legs[(legs["controller"] == "raw") & legs["kind"].isin(KINDS)]
    out = []
    for question, (pa, aa), (pb, ab), metric, op in QUESTIONS:
        a = raw[(raw["profile"] == pa) & (raw["algo"] == aa)]
        b = raw[(raw["profile"] == pb) & (raw["algo"] == ab)]
        if a.empty or b.empty:
            continue
        na, nb = a["seed"].nunique(), b["seed"].nunique()
        values = {"a": agent_name(aa, pa), "a seeds": int(na), "b": agent_name(ab, pb), "b seeds": int(nb)}
        parts = []
        for kind in KINDS:
            d, lo, hi = difference_ci(a[a["kind"] == kind], b[b["kind"] == kind], metric, reps=reps)
            values[f"{kind}: a - b"] = d
            values[f"{kind} 95 % CI"] = f"{lo:.1f} to {hi:.1f}"
            parts.append(verdicts.judge(lo, hi, 0.0, op))
        enough = min(na, nb) >= MIN_SEEDS
        if not enough:
            values["note"] = f"fewer than {MIN_SEEDS} seeds of one agent: not judged"
        out.append(verdicts.Claim(question, verdicts.all_of(parts) if enough else None, values))
    return out
