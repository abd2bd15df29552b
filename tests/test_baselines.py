"""Notebook 03's executed baselines go through the episode loop every agent is evaluated by: the same start, the
same torque rules and the same ends as the benchmark's tracker legs (vinepaper.experiments.baselines)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vinepaper.experiments import baselines
from vinepaper.experiments import benchmark as eb
from vinepaper.sim import benchmark as bm
from vinepaper.sim import mdp


@pytest.fixture(scope="module")
def scenario():
    return bm.load_benchmark(kinds=("synthetic",))[0]


def test_an_executed_leg_is_the_benchmark_trackers_leg(scenario):
    """One leg planned by weighted A* and driven by the baselines' tracker is, state for state, the benchmark's
    tracker leg (the same plan, controller and loop)."""
    one = replace(scenario, waypoints=scenario.waypoints[:2])
    (run,) = baselines.run_baselines(one, planners=("weighted_astar",))
    (leg,) = eb.run_legs(None, [one], "tracker")
    assert run.executed is not None and run.executed.end_reason == leg.end_reason
    np.testing.assert_array_equal(run.executed.points, leg.points)
    assert run.row()["exec_reached"] == leg.finished


def test_executed_baselines_follow_the_test_protocol(scenario):
    runs = baselines.run_baselines(scenario, planners=("weighted_astar", "straight_line"))
    wa, line = runs
    assert line.executed is None and line.geometric is not None  # the straight line is a bound, never driven
    ex = wa.executed
    np.testing.assert_array_equal(ex.states[0, :2], scenario.waypoints_m[0])  # the first waypoint, at rest, pi/2
    assert ex.states[0, 2] == pytest.approx(math.pi / 2) and not ex.states[0, 3:].any()
    q = ex.torques / mdp.TORQUE_QUANTUM  # the torques an agent's would be: clipped and rounded
    np.testing.assert_allclose(q, np.round(q), atol=1e-9)
    assert np.abs(ex.torques).max() <= mdp.MDPParams().action_limit
    # this route has a corner the tracker cut by 0.5 m when it followed the whole plan at once, leaving waypoint 2
    # active until the step limit; leg by leg it aims at every waypoint, and finishes
    assert ex.reached and ex.end_reason == "goal" and len(ex.torques) < 1000
    radius, t = mdp.MDPParams().reward.goal_radius, 0
    for wp in scenario.waypoints_m[1:]:  # every waypoint passed within the acceptance radius, in order
        d = np.hypot(*(ex.points[t:] - wp).T)
        assert d.min() < radius
        t += int(np.argmax(d < radius))
    assert wa.row()["exec_end_reason"] == "goal" and len(ex.cross_track) == len(ex.states)


def test_one_path_over_several_legs_is_followed_without_a_restart(scenario):
    """follow_paths keeps one controller for a whole multi-waypoint chain; follow_legs restarts it at each
    waypoint (and insists on one path per leg)."""
    from vinepaper.experiments.controllers import CONTROLLERS

    (run,) = baselines.run_baselines(scenario, planners=("weighted_astar",))
    whole, _ = baselines.follow_paths(CONTROLLERS["tracker"].start, [run.plan.points], scenario.map.grid,
                                      [scenario.waypoints_m])
    assert (whole[0].reached == -1).any()  # it cuts past a waypoint, which then stays active
    with pytest.raises(ValueError, match="a path per leg"):
        baselines.follow_legs(CONTROLLERS["tracker"].start, [[run.plan.points] * 2], scenario.map.grid,
                              [scenario.waypoints_m])


def test_follow_paths_keeps_each_controller_for_its_whole_chain():
    """The controller is started once per robot and kept through intermediate waypoints."""
    starts = []

    def straight(path_m, grid, params):
        starts.append(len(path_m))
        return lambda state: np.full(4, 5.0)  # full ahead

    grid = np.zeros((60, 60))
    path = np.array([[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]])  # along the start heading, pi/2
    (d,), _ = baselines.follow_paths(straight, [path], grid, [path], max_steps=200)
    assert starts == [3] and d.end_reason == "goal" and (d.reached[1:] > 0).all()
    (short,), _ = baselines.follow_paths(straight, [path], grid, max_steps=200)  # default chain: its ends
    assert short.end_reason == "goal" and len(short.reached) == 2 and starts == [3, 3]
