"""The paper's findings checked on this reproduction (notebook 06): one checker per claim of
:data:`vinepaper.analysis.paper.CLAIMS`, each judged holds / partial / does not hold / cannot judge with the values
it rests on, from Table 1's numbers (:func:`vinepaper.analysis.results.table1`). Pure pandas; no torch.

A comparison of medians over seeds is judged by their 95 % bootstrap intervals (Table 1's ``<algo>_ci_low`` /
``_ci_high``), not by the point estimates alone: a part of a claim holds when the interval lies wholly on the
claimed side, does not hold when it lies wholly on the other, and is not judged when it straddles (or fewer than
three seeds finished, so there is no interval); every part's median, interval and seeds are in the detail. Equal
medians in a ranking are a tie, reported as one, never broken by the order of a list."""

from __future__ import annotations

import numpy as np

from vinepaper import vocabulary
from vinepaper.analysis import stats, verdicts
from vinepaper.analysis.paper import CLAIMS
from vinepaper.analysis.verdicts import Claim

AGENTS = vocabulary.PAPER_AGENTS  # the paper's three, in its order


def _finding(claim_id: str, holds, detail: str, values: dict, unjudged=(), intervals: dict | None = None) -> Claim:
    """``holds`` becomes None (cannot be checked) when it is None or any value it rests on is NaN; ``intervals``
    (``{name: (low, high)}``) join the values as ``<name> CI low`` / ``CI high`` without that check (a part with
    no interval is named in ``unjudged`` by the checker)."""
    ok = None if holds is None or any(np.isnan(v) for v in values.values()) else bool(holds)
    values = dict(values)
    for name, (lo, hi) in (intervals or {}).items():
        values[f"{name} CI low"], values[f"{name} CI high"] = lo, hi
    text, section = CLAIMS[claim_id]
    return Claim(text, ok, values, detail, tuple(unjudged), id=claim_id, paper=section)


def _ci(t1, scenario, metric, algo) -> tuple[float, float, int]:
    return (_cell(t1, scenario, metric, f"{algo}_ci_low"), _cell(t1, scenario, metric, f"{algo}_ci_high"),
            int(np.nan_to_num(_cell(t1, scenario, metric, f"{algo}_n"))))


def _against(lo: float, hi: float, b: float, better) -> str:
    """Where the interval ``[lo, hi]`` lies against ``b`` (:func:`vinepaper.analysis.verdicts.judge`): ``"holds"``
    (wholly on the claimed side), ``"does not hold"`` (wholly on the other) or ``"straddles"`` (or no interval)."""
    return {True: "holds", False: "does not hold", None: "straddles"}[verdicts.judge(lo, hi, b, better)]


def _verdict(parts: dict[str, str]) -> bool | None:
    """All parts judged: any part that does not hold -> False; else any that holds -> True; else None."""
    return verdicts.any_of({"holds": True, "does not hold": False}.get(v) for v in parts.values())


def _with_ci(m: float, lo: float, hi: float, n: int, fmt: str) -> str:
    ci = f"95 % CI {lo:{fmt}}-{hi:{fmt}}" if np.isfinite(lo) else "no interval"
    return f"{m:{fmt}} [{ci}, {n} seeds]"


def _cell(t1, scenario, metric, column) -> float:
    r = t1[(t1["scenario"] == scenario) & (t1["metric"] == metric)]
    return float(r[column].iloc[0]) if len(r) else np.nan


def _pct(v) -> str:
    return f"{v:.1f} %" if np.isfinite(v) else "no finished run"


def _versus_wastar(claim_id, t1, algos, metric, better, unit, fmt) -> Claim:
    """A claim "every agent vs W-A*", each agent judged by its median's interval against W-A*'s value; agents with
    no finished run, and intervals that straddle W-A*'s value, are named as not judged."""
    scen = sorted(t1["scenario"].unique())
    vals = [(s, a, _cell(t1, s, metric, f"{a}_median"), *_ci(t1, s, metric, a), _cell(t1, s, metric, "weighted_astar"))
            for s in scen for a in algos]
    judged = [v for v in vals if np.isfinite(v[2])]
    missing = sorted({f"S{s} {a.upper()}" for s, a, m, *_ in vals if not np.isfinite(m)})
    parts = {f"S{s} {a.upper()}": _against(lo, hi, b, better) for s, a, m, lo, hi, n, b in judged}
    open_ = sorted(k for k, v in parts.items() if v == "straddles")
    detail = "; ".join(f"S{s} {a.upper()} {_with_ci(m, lo, hi, n, fmt)} vs {b:{fmt}} {unit}"
                       for s, a, m, lo, hi, n, b in judged)
    notes = []
    if open_:
        notes.append(f"interval straddles W-A*'s or fewer than 3 seeds, not judged: {', '.join(open_)}")
    if missing:
        notes.append(f"no finished run, not judged: {', '.join(missing)}")
    if notes:
        detail += f" ({'; '.join(notes)})"
    values, intervals = {}, {}
    for s, a, m, lo, hi, _n, b in judged:
        values[f"S{s} {a.upper()}"] = m
        values[f"S{s} W-A*"] = b
        intervals[f"S{s} {a.upper()}"] = (lo, hi)
    return _finding(claim_id, _verdict(parts) if judged else None, detail, values, unjudged=[*open_, *missing],
                    intervals=intervals)


def claim_paths_shorter_than_wastar(t1, algos=AGENTS, **_) -> Claim:
    return _versus_wastar("paths_shorter_than_wastar", t1, algos, "path_length_m", lambda m, b: m < b, "m", ".2f")


def claim_peaks_above_wastar(t1, algos=AGENTS, **_) -> Claim:
    return _versus_wastar("peaks_above_wastar", t1, algos, "max_impassability_pct", lambda m, b: m > b, "%", ".1f")


def claim_safety_reversal(t1, algos=AGENTS, **_) -> Claim | None:
    """SAC below TD3 on scenario 1 and above it on scenario 2, each judged by the two medians' intervals: apart
    in the claimed order (holds), apart in the other (does not hold), or overlapping (not judged)."""
    scen = sorted(t1["scenario"].unique())
    if not {"sac", "td3"} <= set(algos) or len(scen) < 2:
        return None
    s1, s2 = scen[0], scen[1]
    metric = "avg_impassability_pct"
    m = {(s, a): _cell(t1, s, metric, f"{a}_median") for s in (s1, s2) for a in ("sac", "td3")}
    ci = {(s, a): _ci(t1, s, metric, a) for s in (s1, s2) for a in ("sac", "td3")}

    def apart(s, lower, upper) -> str:  # is `lower`'s interval wholly below `upper`'s?
        (llo, lhi, _), (ulo, uhi, _) = ci[(s, lower)], ci[(s, upper)]
        if not all(np.isfinite(v) for v in (llo, lhi, ulo, uhi)):
            return "straddles"
        return "holds" if lhi < ulo else "does not hold" if llo > uhi else "straddles"

    parts = {f"S{s1}": apart(s1, "sac", "td3"), f"S{s2}": apart(s2, "td3", "sac")}
    holds = _verdict(parts) if all(np.isfinite(v) for v in m.values()) else None
    if holds and any(v == "straddles" for v in parts.values()):
        holds = None  # a reversal needs both halves: one of them unjudged leaves the claim unjudged
    detail = "; ".join(f"S{s} SAC " + (_with_ci(m[(s, 'sac')], *ci[(s, 'sac')], ".1f") if np.isfinite(m[(s, 'sac')])
                                       else "no finished run")
                       + " vs TD3 " + (_with_ci(m[(s, 'td3')], *ci[(s, 'td3')], ".1f") if np.isfinite(m[(s, 'td3')])
                                       else "no finished run") for s in (s1, s2))
    return _finding("safety_reversal", holds, detail, {f"S{s} {a.upper()}": v for (s, a), v in m.items()},
                    intervals={f"S{s} {a.upper()}": c[:2] for (s, a), c in ci.items()})


def claim_ppo_in_the_middle(t1, algos=AGENTS, **_) -> Claim | None:
    """PPO strictly between the other two on every (scenario, metric) median; a cell where PPO ties another is a
    tie, reported and not judged (it is neither in the middle nor at an end)."""
    if len(algos) != 3 or "ppo" not in algos:
        return None
    scen = sorted(t1["scenario"].unique())
    values, middle, ties = {}, [], []
    others = [a for a in algos if a != "ppo"]
    for s in scen:
        for metric in stats.METRICS:
            v = {a: _cell(t1, s, metric, f"{a}_median") for a in algos}
            values.update({f"S{s} {metric} {a.upper()}": x for a, x in v.items()})
            lo, hi = sorted(v[a] for a in others)
            if v["ppo"] in (lo, hi):
                ties.append(f"S{s} {metric}")
            else:
                middle.append(lo < v["ppo"] < hi)
    lacking = sorted({a.upper() for s in scen for a in algos
                      if not np.isfinite(_cell(t1, s, "path_length_m", f"{a}_median"))})
    if lacking:
        detail = f"{', '.join(lacking)} finished no run: no ranking"
    else:
        detail = f"PPO in the middle on {sum(middle)} of {len(middle)} (scenario, metric) cells"
        if ties:
            detail += f"; tied with another agent on {', '.join(ties)} (a tie is not judged)"
    holds = (False if not all(middle) else True if middle else None) if not lacking else None
    return _finding("ppo_in_the_middle", holds, detail, values, unjudged=ties)


def claim_ppo_fewest_steps(t1, algos=AGENTS, steps=None, **_) -> Claim | None:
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


def claim_speed_follows_terrain(t1, algos=AGENTS, speed=None, **_) -> Claim | None:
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


def check_claims(t1, steps=None, speed=None, algos=AGENTS) -> dict[str, Claim]:
    """The paper's claims (Sec. 5) checked on this reproduction's Table 1, by claim id; a claim that needs an
    input not given (the step counts, the speed summary, SAC and TD3 both) is left out.

    Claims about every agent against W-A* are judged on the agents with a finished run (a median in ``t1``) and
    name the others in ``detail``; rankings and pairwise claims that need a missing median have ``holds`` None.

    :param t1: :func:`table1`; :param steps: :func:`success_table`; :param speed: :func:`speed_terrain_summary`.
    """
    return dict(verdicts.run_checks(CHECKS, t1=t1, algos=algos, steps=steps, speed=speed))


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
