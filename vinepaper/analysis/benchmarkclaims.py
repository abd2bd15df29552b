"""The scenario benchmark's claims (notebook 07, ``figures/findings_generalisation.md``): one checker per claim in
:data:`CHECKS`, run as the paper's claims are (:data:`vinepaper.analysis.findings.CHECKS`, both by
:func:`vinepaper.analysis.verdicts.run_checks`), each a :class:`~vinepaper.analysis.verdicts.Claim`.

Every claim is judged by its 95 % bootstrap interval over scenarios and seeds (``finished``'s ``ci_low`` /
``ci_high``, :func:`vinepaper.analysis.generalisation.legs_finished_table`): a share "at least 90 %" holds where the
interval lies at or above 90 %, does not where it lies below, and is not judged where it straddles. The hybrid's
claims are judged at each agent's ``k`` chosen on validation (``chosen``), with intervals from the benchmark's leg
rows (``legs``). A checker takes the keyword inputs ``finished``, ``controllers``, ``per_seed``, ``chosen`` and
``legs`` and returns a claim, several, or None. Pure pandas/numpy; no torch.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vinepaper.analysis import verdicts
from vinepaper.analysis.generalisation import POOL_PROFILES, TARGET_PCT, legs_finished_ci, legs_finished_difference_ci
from vinepaper.analysis.verdicts import Claim

KINDS = ("aerial", "synthetic", "test")


def _raw(finished):
    return finished[finished["controller"] == "raw"]


def _pct(agent_rows, kind):
    r = agent_rows[agent_rows["kind"] == kind]
    return None if r.empty else float(r["legs_finished_pct"].iloc[0])


def _ci(agent_rows, kind) -> tuple[float, float]:
    r = agent_rows[agent_rows["kind"] == kind]
    return (np.nan, np.nan) if r.empty else (float(r["ci_low"].iloc[0]), float(r["ci_high"].iloc[0]))


def _at_least(lo, hi, target=TARGET_PCT):
    return verdicts.judge(lo, hi, target, ">=")


def _quick(finished):
    """The paper-protocol agents' raw rows: trained on its five routes (no pool profile)."""
    raw = _raw(finished)
    return raw[~raw["profile"].isin(POOL_PROFILES)]


def _general(finished):
    raw = _raw(finished)
    return raw[raw["profile"] == "general"]


def _best_general(general):
    """``(best, per, full)``: the general agent best on its worse of aerial and synthetic (the first where no agent
    has both), each agent's share per kind, and those with both."""
    per = {a: {k: _pct(g, k) for k in KINDS} for a, g in general.groupby("agent")}
    full = {a: v for a, v in per.items() if v["aerial"] is not None and v["synthetic"] is not None}
    best = max(full, key=lambda a: min(full[a]["aerial"], full[a]["synthetic"])) if full else next(iter(per))
    return best, per, full


def _best_seed(per_seed, kind) -> dict:
    if per_seed is None or per_seed[per_seed["kind"] == kind].empty:
        return {}
    r = per_seed[per_seed["kind"] == kind].sort_values("legs_finished_pct", ascending=False).iloc[0]
    return {f"best single seed ({r['agent']} seed {int(r['seed'])}), {kind} %": float(r["legs_finished_pct"])}


def claim_paper_protocol_generalises(finished, per_seed=None, **_) -> Claim:
    quick = _quick(finished)
    per_agent = {a: {k: _pct(g, k) for k in KINDS} for a, g in quick.groupby("agent")}
    have = {a: v for a, v in per_agent.items() if v["aerial"] is not None}
    if not have:
        return Claim("The paper-protocol agents generalise beyond the two test crops", None,
                     {"note": "no aerial benchmark legs (the aerial map was not available)"})
    seeds_q = None if per_seed is None else per_seed[~per_seed["profile"].isin(POOL_PROFILES)]
    best = max(have, key=lambda a: have[a]["aerial"])
    v = have[best]
    lo, hi = _ci(quick[quick["agent"] == best], "aerial")
    return Claim("The paper-protocol agents generalise beyond the two test crops: the best finishes at "
                 f"least {TARGET_PCT:.0f} % of the aerial benchmark's legs",
                 _at_least(lo, hi),
                 {"best agent": best, "its aerial legs finished %": v["aerial"],
                  "95 % CI": f"{lo:.1f}-{hi:.1f}", "its synthetic %": v["synthetic"],
                  "its test %": v["test"], **_best_seed(seeds_q, "aerial")})


def claim_general_agent_finishes_the_benchmark(finished, **_) -> Claim:
    text = (f"The best general agent finishes at least {TARGET_PCT:.0f} % of the aerial and of the synthetic "
            "legs")
    general = _general(finished)
    if general.empty:
        return Claim(text, None, {"note": "no general agents evaluated"})
    best, _, full = _best_general(general)
    if not full:
        return Claim(text, None, {"note": "no aerial benchmark legs (the aerial map was not available)"})
    v, mine = full[best], general[general["agent"] == best]
    parts = [_at_least(*_ci(mine, k)) for k in ("aerial", "synthetic")]
    return Claim(text, verdicts.all_of(parts),
                 {"agent": best, "seeds": int(mine["seeds"].iloc[0]),
                  "aerial %": v["aerial"],
                  "aerial 95 % CI": "{:.1f}-{:.1f}".format(*_ci(mine, "aerial")),
                  "synthetic %": v["synthetic"],
                  "synthetic 95 % CI": "{:.1f}-{:.1f}".format(*_ci(mine, "synthetic"))})


def claim_general_agent_no_worse_on_the_tests(finished, **_) -> Claim:
    general = _general(finished)
    if general.empty:
        return Claim("The general agents are no worse than the paper-protocol agents on the two tests",
                     None, {"note": "no general agents evaluated"})
    best, per, _ = _best_general(general)
    algo = general[general["agent"] == best]["algo"].iloc[0]
    quick = _quick(finished)
    same = quick[quick["algo"] == algo]
    tq, t = _pct(same, "test"), per[best]["test"]
    (glo, ghi), (qlo, _) = _ci(general[general["agent"] == best], "test"), _ci(same, "test")
    # no worse: its interval wholly at or above the paper-protocol agent's share; worse: wholly below its interval
    holds = None if tq is None or t is None else True if verdicts.judge(glo, ghi, tq, ">=") else \
        False if verdicts.judge(glo, ghi, qlo, ">=") is False else None
    return Claim("The best general agent is no worse on the two tests than the paper-protocol agent "
                 "of its algorithm",
                 holds,
                 {f"{best} test %": t, "its 95 % CI": f"{glo:.1f}-{ghi:.1f}",
                  "seeds": int(general[general["agent"] == best]["seeds"].iloc[0]),
                  "paper-protocol test %": tq,
                  "paper-protocol seeds": int(same["seeds"].iloc[0]) if len(same) else 0})


def claim_hybrid(controllers: pd.DataFrame, chosen: pd.DataFrame | None = None, legs: pd.DataFrame | None = None,
                 **_) -> list[Claim]:
    """The hybrid's claims, each agent's hybrid at the ``k`` chosen on the validation scenarios (``chosen``:
    :func:`~vinepaper.analysis.generalisation.choose_k`), judged by bootstrap intervals over the benchmark's
    scenarios and seeds from its leg rows (``legs``): a paired interval of the difference against the raw
    waypoints, the hybrid's own against the tracker's share. Not judged without a choice (choosing it on the
    benchmark would report the benchmark's best, not a setting made apart from it), nor without leg rows, nor
    where the interval straddles."""
    out = []
    pick = {} if chosen is None else {(p, a): (k, v) for p, a, k, v in zip(
        chosen["profile"], chosen["algo"], chosen["k_m"], chosen["legs_finished_pct"], strict=True)}
    bench = controllers[controllers["controller"] != "tracker"]
    for agent, g in bench.groupby("agent", sort=False):
        r = g[g["controller"] == "raw"]
        if r.empty or not (g["controller"] == "hybrid").any():
            continue
        claim = (f"{agent}: the hybrid (W-A* waypoints every k m, k chosen on the validation scenarios) finishes "
                 "more benchmark legs than the agent on the raw waypoints")
        key = (g["profile"].iloc[0], g["algo"].iloc[0])
        if key not in pick:
            out.append(Claim(claim, None,
                             {"note": "no validation legs: k cannot be chosen apart from the benchmark"}))
            continue
        k = pick[key][0]
        h = g[(g["controller"] == "hybrid") & np.isclose(g["k_m"].astype(float), k)]
        if h.empty:
            out.append(Claim(claim, None,
                             {"note": f"no benchmark legs of the hybrid at the chosen k = {k:g} m"}))
            continue
        values = {"raw %": float(r["legs_finished_pct"].iloc[0]), "chosen k [m]": float(k),
                  f"hybrid k={k:g} m %": float(h["legs_finished_pct"].iloc[0])}
        if legs is None:
            out.append(Claim(claim, None, {**values, "note": "no leg rows: no interval"}))
            continue
        mine = legs[(legs["profile"] == key[0]) & (legs["algo"] == key[1]) & (legs["kind"] != "test")]
        d, lo, hi = legs_finished_difference_ci(
            mine[(mine["controller"] == "hybrid") & np.isclose(mine["k_m"].astype(float), k)],
            mine[mine["controller"] == "raw"])
        # more legs: the paired interval of the difference wholly above 0; wholly at or below 0: not more
        out.append(Claim(claim, verdicts.judge(lo, hi, 0.0, ">"),
                         {**values, "difference [points]": round(d, 1),
                          "95 % CI (paired, scenarios and seeds)": f"{lo:.1f} to {hi:.1f}"}))
    trk = controllers[controllers["controller"] == "tracker"]
    claim = ("The hybrid of the agent best on validation (at its chosen k) finishes as many benchmark legs as W-A* + "
             "the pure-pursuit tracker")
    hyb = controllers[controllers["controller"] == "hybrid"]
    if trk.empty or hyb.empty:
        return out

    def at(key, k):
        return (hyb["profile"] == key[0]) & (hyb["algo"] == key[1]) & np.isclose(hyb["k_m"].astype(float), k)

    have = {key: kv for key, kv in pick.items() if at(key, kv[0]).any()}
    if not have:
        out.append(Claim(claim, None,
                         {"note": "no validation legs: neither the agent nor its k can be chosen apart from "
                          "the benchmark"}))
        return out
    (profile, algo), (k, val_pct) = max(have.items(), key=lambda kv: (kv[1][1], kv[1][0]))
    best = hyb[at((profile, algo), k)].iloc[0]
    tracker = float(trk["legs_finished_pct"].iloc[0])
    values = {"agent": best["agent"], "its validation legs finished %": float(val_pct),
              f"its hybrid k={k:g} m on the benchmark %": float(best["legs_finished_pct"]), "W-A* + tracker %": tracker}
    if legs is None:
        out.append(Claim(claim, None, {**values, "note": "no leg rows: no interval"}))
        return out
    mine = legs[(legs["profile"] == profile) & (legs["algo"] == algo) & (legs["kind"] != "test")
                & (legs["controller"] == "hybrid") & np.isclose(legs["k_m"].astype(float), k)]
    _, lo, hi = legs_finished_ci(mine)
    # as many legs: the tracker's share inside or below the hybrid's interval; above it: fewer
    out.append(Claim(claim, verdicts.judge(lo, hi, tracker, ">="),
                     {**values, "its 95 % CI (scenarios and seeds)": f"{lo:.1f}-{hi:.1f}"}))
    return out


#: One checker per claim of the benchmark, in the order ``figures/findings_generalisation.md`` lists them.
CHECKS = {
    "paper_protocol_generalises": claim_paper_protocol_generalises,
    "general_agent_finishes_the_benchmark": claim_general_agent_finishes_the_benchmark,
    "general_agent_no_worse_on_the_tests": claim_general_agent_no_worse_on_the_tests,
    "hybrid": claim_hybrid,
}


def findings(finished: pd.DataFrame, controllers: pd.DataFrame, per_seed: pd.DataFrame | None = None,
             chosen: pd.DataFrame | None = None, legs: pd.DataFrame | None = None) -> list[Claim]:
    """Every claim of :data:`CHECKS`, in order, from the benchmark's tables: ``finished``
    (:func:`~vinepaper.analysis.generalisation.legs_finished_table`), ``controllers``
    (:func:`~vinepaper.analysis.generalisation.controller_table`), ``per_seed``, the hybrid's ``k`` ``chosen`` on
    validation and the leg rows ``legs``."""
    return [c for _, c in verdicts.run_checks(CHECKS, finished=finished, controllers=controllers,
                                              per_seed=per_seed, chosen=chosen, legs=legs)]


def findings_markdown(items: list[Claim], note: str) -> str:
    """The benchmark's claims and the open questions (:class:`~vinepaper.analysis.verdicts.Claim`) as
    ``figures/findings_generalisation.md``: one line each, its verdict, its text and the values it rests on."""
    lines = [note, "", "# Beyond the paper's two crops: the scenario benchmark's claims", ""]
    for it in items:
        mark = {True: "holds", False: "does not hold", None: "not judged"}[it.holds]
        vals = "; ".join(f"{k}: {v:.1f}" if isinstance(v, float) else f"{k}: {v}" for k, v in it.values.items())
        lines.append(f"- **{mark}** — {it.claim} ({vals})")
    return "\n".join(lines) + "\n"
