"""Notebook 07's failure gallery: the unfinished raw legs it shows (per mode, in first-seen order, the test crops and
finished legs left out) and each one driven again from its committed policy, as the leg protocol drives it."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

from vinepaper import paths
from vinepaper.experiments import benchmark as eb
from vinepaper.experiments.failurecases import failure_cases, plot_failure_cases
from vinepaper.sim import benchmark as bm


def _row(sc, leg, failure, *, finished=False, kind="synthetic", controller="raw"):
    return {"scenario": sc.name, "leg": leg, "failure": failure, "finished": finished, "kind": kind,
            "controller": controller, "profile": "quick", "algo": "ppo", "seed": 0}


def test_the_gallery_takes_n_legs_per_mode_in_first_seen_order_and_drives_each_again():
    from vinepaper.agents import load_policy

    scen = bm.load_benchmark(kinds=("synthetic",))[:2]
    a, b = scen
    legs = pd.DataFrame([_row(a, 0, "stalled", finished=True), _row(a, 1, "spinning"), _row(b, 0, "test crop",
                         kind="test"), _row(a, 2, "pinned", controller="hybrid"), _row(b, 1, "stalled"),
                         _row(b, 2, "spinning"), _row(a, 3, "spinning")])
    sources = {"quick": (paths.PRETRAINED / "quick", {"ppo": [0]})}
    cases = failure_cases(legs, scen, sources, 2)
    assert [(c.mode, c.row["scenario"], c.row["leg"]) for c in cases] == [
        ("spinning", a.name, 1), ("spinning", b.name, 2), ("stalled", b.name, 1)]
    policy = load_policy("ppo", paths.PRETRAINED / "quick" / "ppo-seed0" / paths.POLICY_FILE)
    first = cases[0]
    np.testing.assert_array_equal(first.scenario.waypoints, a.waypoints[1:3])
    again = eb.run_legs(policy, [first.scenario], "raw")[0]
    np.testing.assert_array_equal(first.run.points, again.points)
    assert [c.mode for c in failure_cases(legs, scen, sources, 1)] == ["spinning", "stalled"]
    assert failure_cases(legs, scen, sources, 0) == []
    with pytest.raises(ValueError, match=">= 0"):
        failure_cases(legs, scen, sources, -1)
    fig = plot_failure_cases(cases, 2, name=lambda algo, profile: f"{algo}/{profile}")
    axes = fig.axes
    assert len(axes) == 2 * 2 and [ax.axison for ax in axes] == [True, True, True, False]
    assert axes[0].get_title().startswith("spinning: ppo/quick seed 0")
