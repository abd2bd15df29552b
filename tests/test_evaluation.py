"""The test protocol (vinepaper.experiments.evaluation): waypoints, recurrent resets, stops, metrics and storage."""

import numpy as np
import pytest

from vinepaper.agents.scripted import ScriptedAgent
from vinepaper.experiments import evaluation
from vinepaper.sim import metrics, trace
from vinepaper.sim.scenarios import Scenario
from vinepaper.sim.terrain import PassabilityMap

FREE = np.zeros((80, 80))


def scenario(grid=FREE, cells=((20, 20), (20, 50), (50, 50))):
    pm = PassabilityMap(np.asarray(grid, dtype=np.float64))
    return Scenario("open", pm, None, np.array(cells), 0.0)


class Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((1, 4)), state


class Straight:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((1, 4), 10.0), state


def test_controller_visits_every_waypoint_with_a_reset_at_each():
    agent = ScriptedAgent()
    sc = scenario()
    ev = evaluation.evaluate_scenario(agent, sc)
    tr = ev.trace
    assert tr.success and tr.end_reason == "goal"
    assert (np.diff(tr.reached) > 0).all() and tr.reached[-1] == len(tr)
    # the recurrent state starts fresh at the start and again at each of the two intermediate switches
    assert agent.resets == 1 + (len(sc.waypoints) - 2)
    # the waypoint index steps up exactly where a waypoint was reached
    assert list(np.unique(tr.waypoint)) == [1, 2]
    assert (tr.waypoint[: tr.reached[1]] == 1).all() and (tr.waypoint[tr.reached[1]:] == 2).all()
    # the metrics are the planners' functions on the executed positions
    assert ev.metrics == metrics.route_metrics(sc.map.grid, tr.points)
    straight = 3.0 + 3.0
    assert straight - 0.6 <= ev.metrics.path_length_m <= straight * 1.5
    assert ev.metrics.max_impassability_pct == 0.0
    row = ev.row()
    assert row["waypoints_reached"] == 3 and row["success"]


def test_starts_at_rest_heading_pi_over_2_and_stops_at_the_step_limit():
    tr = evaluation.rollout(Zero(), FREE, scenario().waypoints_m, max_steps=40)
    assert tr.end_reason == "step_limit" and len(tr) == 40 and not tr.success
    assert tr.states[0, 2] == pytest.approx(np.pi / 2) and tr.states[0, 3] == 0.0
    assert (tr.reached[1:] == -1).all()


@pytest.mark.parametrize("until", ["route", "episode"])
def test_a_step_limit_below_one_is_refused_with_its_name(until):
    for bad in (0, -5, 2.5, True, "10"):
        with pytest.raises(ValueError, match="max_steps must be a whole number of steps >= 1"):
            evaluation.rollout(Zero(), FREE, scenario().waypoints_m, max_steps=bad, until=until)
    assert len(evaluation.rollout(Zero(), FREE, scenario().waypoints_m, max_steps=1, until=until)) == 1


def test_collisions_are_recorded_but_do_not_stop_the_run_and_off_map_does():
    grid = FREE.copy()
    grid[:, 40:] = 1.0  # a wall the straight-driving robot runs into and then leaves the map through
    tr = evaluation.rollout(Straight(), grid, np.array([[2.0, 2.0], [2.0, 7.0]]), theta0=np.pi / 2, max_steps=400)
    assert tr.first_failure[0] == "collision" and tr.first_failure[1] > 0
    assert tr.end_reason == "off_map"
    assert len(tr) > tr.first_failure[1]


def test_policy_without_predict_is_refused():
    with pytest.raises(TypeError, match="predict"):
        evaluation.rollout(lambda obs: obs, FREE, scenario().waypoints_m)


def test_segment_rollouts_draw_seeded_headings_per_leg():
    sc = scenario()
    a = evaluation.segment_rollouts(ScriptedAgent(), sc, n_per_leg=2, seed=3, max_steps=300)
    b = evaluation.segment_rollouts(ScriptedAgent(), sc, n_per_leg=2, seed=3, max_steps=300)
    assert len(a) == 4
    assert [t.states[0, 2] for t in a] == [t.states[0, 2] for t in b]
    assert len({round(t.states[0, 2], 6) for t in a}) == 4
    assert all(t.success for t in a)


def test_saved_evaluation_round_trips(tmp_path):
    sc = scenario()
    res = evaluation.evaluate_agent(ScriptedAgent(), [sc], n_per_leg=1, seed=0)
    path = evaluation.save_evaluation(tmp_path, res, algo="scripted", seed=0)
    data = trace.load_results(path)
    assert data["algo"] == "scripted"
    assert data["rows"][0]["path_length_m"] == res["evaluations"][0].metrics.path_length_m
    assert len(data["segments"]) == 2
    back = trace.load_trace(trace.trace_path(tmp_path, "open"))
    tr = res["evaluations"][0].trace
    np.testing.assert_array_equal(back.states, tr.states)
    assert back.end_reason == tr.end_reason and back.first_failure == tr.first_failure
    assert len(trace.segment_paths(tmp_path, "open")) == 2
    table = tr.table()
    assert set(table) == set(trace.TRACE_FIELDS) and all(len(v) == len(tr) for v in table.values())


def test_bad_rollout_counts_are_named_before_anything_runs():
    from vinepaper.experiments.evaluation import evaluate_agent

    for bad in (-1, 0, "many", 1.5, True):
        with pytest.raises(ValueError, match="n_per_leg must be a whole number >= 1"):
            evaluate_agent(object(), [], n_per_leg=bad)
    with pytest.raises(ValueError, match="seed must be a whole number >= 0"):
        evaluate_agent(object(), [], seed=-3)


@pytest.mark.parametrize("until", ["route", "episode"])
def test_the_one_loop_drives_each_robot_of_a_batch_as_it_would_alone(until):
    """``drive`` is every evaluation's loop: robots that reach their goals, hit a wall, leave the map or run out
    of steps, driven together, give each exactly the trace it gets alone (``rollout``)."""
    from vinepaper.sim.terrain import MapStack

    grid = FREE.copy()
    grid[60:, :] = 1.0  # a wall across the far end
    maps = MapStack([grid])
    routes = [np.array(r, dtype=np.float64) for r in (
        [[2.0, 2.0], [2.0, 5.0], [4.0, 5.0]],  # two legs on free ground
        [[3.0, 3.0], [7.5, 3.0]],  # a goal behind the wall
        [[2.0, 2.0], [2.2, 2.0]],  # a goal at once
        [[6.5, 6.5], [1.0, 1.0]],  # a long way, out of steps
    )]
    headings = np.array([np.pi / 2, 0.0, 0.3, -2.0])
    together = evaluation.drive(ScriptedAgent(), maps, [0] * 4, routes, theta0=headings, max_steps=250,
                                until=until)
    ends = set()
    for d, r, th in zip(together, routes, headings, strict=True):
        alone = evaluation.rollout(ScriptedAgent(), grid, r, theta0=float(th), max_steps=250, until=until)
        np.testing.assert_array_equal(d.states, alone.states)
        np.testing.assert_array_equal(d.actions, alone.actions)
        np.testing.assert_array_equal(d.rewards, alone.rewards)
        np.testing.assert_array_equal(d.reached, alone.reached)
        assert (d.end_reason, d.first_failure) == (alone.end_reason, alone.first_failure)
        ends.add(d.end_reason)
    assert "goal" in ends and len(ends) >= 2  # the batch mixes outcomes
    assert together[0].finished and together[0].reached[0] == 0 and (np.diff(together[0].reached) > 0).all()


def test_perturbed_starts_stay_within_their_bounds_and_each_rollout_is_the_test_protocol_from_its_start():
    from vinepaper.experiments import perturbed

    d = perturbed.perturbations(64, seed=3, scenario_index=1)
    assert d.shape == (64, 3) and np.abs(d[:, 0]).max() <= 0.5 and np.abs(d[:, 1:]).max() <= 0.01
    assert np.abs(d[:, 0]).max() > 0.4 and np.abs(d[:, 1:]).max() > 0.008  # the whole range is drawn
    np.testing.assert_array_equal(d, perturbed.perturbations(64, seed=3, scenario_index=1))
    assert not np.array_equal(d, perturbed.perturbations(64, seed=3, scenario_index=0))
    with pytest.raises(ValueError, match="k must be"):
        perturbed.perturbations(0, seed=0, scenario_index=0)
    sc = scenario()
    rows = perturbed.perturbed_rollouts(ScriptedAgent(), sc, k=3, seed=0, max_steps=400)
    assert [r["rollout"] for r in rows] == [0, 1, 2] and all(r["success"] for r in rows)
    draws = perturbed.perturbations(3, seed=0, scenario_index=0)
    for r, (dth, dx, dy) in zip(rows, draws, strict=True):
        start = sc.waypoints_m.copy()
        start[0] += (dx, dy)
        alone = evaluation.rollout(ScriptedAgent(), sc.map.grid, start, theta0=np.pi / 2 + np.radians(dth),
                                   max_steps=400)
        m = metrics.route_metrics(sc.map.grid, alone.points)
        assert r["n_steps"] == m.n_steps and r["path_length_m"] == m.path_length_m and r["dtheta_deg"] == dth
