"""The paper's open questions on the benchmark: two agents' difference with a bootstrap interval over scenarios and
each agent's seeds, judged by the one rule; hand-built legs."""

import numpy as np
import pandas as pd
import pytest

from vinepaper.analysis import ablations


def _legs(profile, algo, seeds, finished_of, impass=10.0, kinds=("aerial", "synthetic"), scenarios=6, steps=100):
    rows = []
    for kind in kinds:
        for s in seeds:
            for c in range(scenarios):
                for leg in range(3):
                    rows.append({"profile": profile, "algo": algo, "seed": s, "controller": "raw", "kind": kind,
                                 "scenario": f"{kind}{c}", "leg": leg, "finished": finished_of(s, c, leg),
                                 "avg_impassability_pct": impass + c, "max_impassability_pct": 5 * impass + c,
                                 "n_steps": steps + 10 * c + leg})
    return pd.DataFrame(rows)


def test_difference_by_hand_and_its_interval():
    a = _legs("quick", "sac", [0, 1, 2], lambda s, c, leg: True, kinds=("aerial",))
    b = _legs("quick", "sac_nomem", [0, 1, 2], lambda s, c, leg: leg == 0, kinds=("aerial",))
    d, lo, hi = ablations.difference_ci(a, b, reps=500)
    assert d == pytest.approx(200.0 / 3)
    assert lo == pytest.approx(d) and hi == pytest.approx(d)  # every resample the same: all scenarios and seeds alike
    b2 = _legs("quick", "sac_nomem", [0, 1, 2], lambda s, c, leg: c < 3, kinds=("aerial",))  # half the scenarios
    d2, lo2, hi2 = ablations.difference_ci(a, b2, reps=500)
    assert d2 == 50.0 and lo2 < 50.0 < hi2 and lo2 >= 0.0
    m, mlo, mhi = ablations.difference_ci(a.assign(avg_impassability_pct=5.0), a, "avg_impassability_pct", reps=200)
    assert m == 5.0 - float(np.median(10.0 + np.arange(6))) and mlo <= m <= mhi


def test_answers_hold_where_the_interval_is_wholly_on_the_claimed_side_and_need_three_seeds():
    sac = _legs("quick", "sac", [0, 1, 2], lambda s, c, leg: True)
    nomem = _legs("quick", "sac_nomem", [0, 1, 2], lambda s, c, leg: leg == 0)
    (memory,) = ablations.answers(pd.concat([sac, nomem]), reps=300)
    assert memory.holds is True and memory.values["a"] == "SAC" and memory.values["b seeds"] == 3
    (reverse,) = ablations.answers(pd.concat([sac.assign(algo="sac_nomem"), nomem.assign(algo="sac")]), reps=300)
    assert reverse.holds is False
    (two,) = ablations.answers(pd.concat([sac, nomem[nomem["seed"] < 2]]), reps=300)
    assert two.holds is None and "fewer than 3 seeds" in two.values["note"]
    assert ablations.answers(sac, reps=50) == []  # a question without both agents is not asked
    safe = _legs("quick-safespeed", "sac", [0, 1, 2], lambda s, c, leg: True, impass=4.0, steps=130)
    both = [q.holds for q in ablations.answers(pd.concat([sac, safe]), reps=300)]
    # lower average and peak impassability; as many legs in every resample; and more steps per finished leg
    assert both == [True, True, True, True]
    slower = [q.holds for q in ablations.answers(pd.concat([sac, safe.assign(n_steps=safe["n_steps"] - 60)]),
                                                 reps=300)]
    assert slower[-1] is False  # fewer steps: the cost in steps does not hold


def test_the_pipeline_reruns_the_questions_when_another_profiles_run_is_committed(tmp_path):
    """The generalisation notebook answers the questions from other profiles' committed runs: the pipeline takes
    their leg tables and evaluations as its inputs (a new safe-speed seed reruns it), never its own profile's."""
    from vinepaper.experiments import runtables

    for rel in ("quick-safespeed/sac-seed3/benchmark.csv.gz", "quick-safespeed/sac-seed3/evaluation.json",
                "quick-safespeed/ppo-seed0/benchmark.csv.gz", "quick/sac-seed0/benchmark.csv.gz",
                "general/ppo-seed1/validation.csv.gz", "controllers/mppi-benchmark.csv.gz"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    shown = {str(f.relative_to(tmp_path)) for f in runtables.shown_beside("quick", ablations.agents(), tmp_path)}
    assert shown == {"quick-safespeed/sac-seed3/benchmark.csv.gz", "quick-safespeed/sac-seed3/evaluation.json",
                     "general/ppo-seed1/validation.csv.gz", "controllers/mppi-benchmark.csv.gz"}
    assert "quick/sac-seed0/benchmark.csv.gz" in {
        str(f.relative_to(tmp_path)) for f in runtables.shown_beside("general", ablations.agents(), tmp_path)}


def test_notebook_06_shows_the_questions_agents_side_by_side_each_once_by_its_vocabulary_name():
    from vinepaper import vocabulary

    side = ablations.side_by_side()
    wanted = {a if p == ablations.PROFILE else f"{a}@{p}" for p, a in ablations.agents()}
    assert set(side) == wanted and len(side) == len(wanted)
    assert all(vocabulary.term(name) is not None for name in side)  # each has its label and colour
    order = [t.name for t in vocabulary.TERMS]
    assert side == sorted(side, key=order.index)
    assert "sac@quick-safespeed" in side and "sac_nomem" in side and "ppo" in side
