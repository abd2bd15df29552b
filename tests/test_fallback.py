"""The fallback switch: the tracker drives exactly where the look-ahead impassability reaches the threshold, the agent
elsewhere; its table's threshold is chosen on validation legs alone; only a path agent has one."""

import numpy as np
import pandas as pd
import pytest

from vinepaper.agents.fallback import DISTANCE, POINTS, FallbackPolicy
from vinepaper.agents.pathfollow import PATH_DIM, PathPolicy
from vinepaper.experiments import evaluation
from vinepaper.sim import mdp
from vinepaper.sim.passability import MapStack


class Full:  # a path agent that always asks for full forward torque on every motor
    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        assert obs.shape[1] == 407 + PATH_DIM
        return np.ones((len(obs), 4), np.float32), state


def _field():
    """An open field with a wall of rough ground (impassability 0.8) across it 3 m ahead of the start."""
    grid = np.zeros((121, 121), dtype=np.float32)
    grid[50:60, :] = 0.8
    return grid


def test_the_tracker_drives_exactly_where_the_ground_ahead_is_rough_and_the_agent_elsewhere():
    grid = _field()
    maps, params = MapStack([grid]), mdp.MDPParams()
    # robot 0 at (2, 6) heading +x: the rough rows 50-59 (5.0-5.9 m) are 3 m ahead, beyond the 1 m look-ahead;
    # robot 1 at (4.5, 6): they start 0.5 m ahead, half the look-ahead's points on them (T_ahead = 0.8 x 3/5)
    state = mdp.reset_state(np.zeros(2, np.int64), np.array([[2.0, 6.0], [4.5, 6.0]]), np.array([[10.0, 6.0]] * 2),
                            0.0, params)
    t_ahead = mdp.lookahead_impassability(state.robot, state.map_id, maps, DISTANCE, POINTS)
    np.testing.assert_allclose(t_ahead, [0.0, 0.8 * 3 / 5], atol=1e-6)
    obs = mdp.observe(state, maps, params)
    for threshold, want in ((0.4, [False, True]), (0.5, [False, False]), (0.0, [True, True])):
        fb = FallbackPolicy(PathPolicy(Full(), "residual", 3.0), threshold)
        fb.observe_state(state, maps, params)
        torque, _ = fb.predict(obs, None, np.ones(2, bool), deterministic=True)
        tracker = np.stack([f.pursuit.torque for f in fb.inner.followers])
        agent = np.clip(tracker + 3.0, -10, 10)  # the residual's full action: the tracker's torque + 3 N m
        np.testing.assert_array_equal(torque, np.where(np.array(want)[:, None], tracker, agent))
        assert fb.history[-1].tolist() == want
    assert fb.shares([1, 0]).tolist() == [1.0, 0.0]


def test_threshold_zero_is_the_tracker_and_above_one_is_the_agent_through_the_episode_loop():
    grid = _field()
    maps, chains = MapStack([grid]), [np.array([[2.0, 6.0], [9.0, 6.0]])]

    def run(policy):
        (d,) = evaluation.drive(policy, maps, [0], chains, theta0=0.0, until="route", max_steps=300)
        return d

    class Zero(Full):
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.zeros((len(obs), 4), np.float32), state

    tracker_alone = run(PathPolicy(Zero(), "residual"))
    np.testing.assert_array_equal(run(FallbackPolicy(PathPolicy(Full(), "residual"), 0.0)).states,
                                  tracker_alone.states)
    agent = run(PathPolicy(Full(), "residual"))
    never = FallbackPolicy(PathPolicy(Full(), "residual"), 1.5)
    np.testing.assert_array_equal(run(never).states, agent.states)
    assert not np.stack(never.history).any()
    mixed = FallbackPolicy(PathPolicy(Full(), "residual"), 0.3)
    d = run(mixed)
    share = float(mixed.shares([len(d.states) - 1])[0])
    assert 0.0 < share < 1.0  # the tracker took over before the rough rows, the agent drove the open field


def test_bad_thresholds_and_agents_without_a_path_are_refused():
    with pytest.raises(ValueError, match="impassability >= 0"):
        FallbackPolicy(PathPolicy(Full(), "residual"), float("nan"))
    with pytest.raises(TypeError, match="only sac_residual and sac_path follow a path"):
        FallbackPolicy(Full(), 0.5)
    from vinepaper.experiments.fallback import fallback_run

    with pytest.raises(ValueError, match="no tracker to fall back on.*sac_residual, sac_path"):
        fallback_run("runs/quick/sac-seed0", "sac")


def test_the_threshold_is_chosen_on_validation_legs_alone():
    from vinepaper.experiments.fallback import choose

    def legs(table, threshold, finished, collisions, steps=100):
        return [{"table": table, "threshold": threshold, "finished": f, "collision_steps": collisions,
                 "n_steps": steps} for f in finished]

    rows = (legs("validation", 0.2, [1, 1, 0], 5) + legs("validation", 0.5, [1, 1, 1], 9)
            + legs("validation", 0.8, [1, 1, 1], 3) + legs("benchmark", 0.2, [1] * 50, 0))
    assert choose(pd.DataFrame(rows)) == 0.8  # most finished, then fewer collision steps; the benchmark ignored
    tie = legs("validation", 0.35, [1, 0], 2) + legs("validation", 0.65, [1, 0], 2)
    assert choose(pd.DataFrame(tie)) == 0.65  # a full tie: the agent drives more
    with pytest.raises(ValueError, match="no validation legs"):
        choose(pd.DataFrame(legs("benchmark", 0.2, [1], 0)))


def test_the_fallback_table_is_registered_with_its_step_command_and_settings():
    from vinepaper.experiments import pretrained, runtables, steps
    from vinepaper.profiles import load_profile

    spec = runtables.get("fallback")
    assert spec.file == steps.TABLES["fallback"] == "fallback.csv.gz" and spec.file in pretrained.TABLES
    assert "vinepaper/agents/fallback.py" in steps.input_files("fallback")
    assert spec.settings_for(load_profile("beyond")) == {"n_synthetic": load_profile("beyond").validation_vineyards}
    t = pd.DataFrame({"table": ["validation"] * 3 + ["benchmark"], "threshold": [0.2, 0.5, 0.5, 0.5],
                      "kind": ["synthetic", "synthetic", "aerial", "aerial"], "scenario": ["s1", "s2", "a", "b"]})
    assert spec.settings_of(t) == {"n_synthetic": 2, "thresholds": (0.2, 0.5)}


def test_the_switch_at_zero_drives_the_benchmarks_tracker_row_leg_for_leg():
    """Threshold 0 hands every step to the tracker: on the benchmark's legs the fallback's rows are the agent-free
    tracker's, in every compared column (both are driven by the one episode loop)."""
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import fallback
    from vinepaper.sim.world import World

    scenarios = eb.scenarios_for(World("synthetic"))[:1]
    switched = fallback.drive(PathPolicy(Full(), "residual", 3.0), scenarios, 0.0)
    tracker = eb.leg_rows(eb.run_legs(None, scenarios, "tracker"), scenarios)
    assert len(switched) == len(tracker) > 1
    compared = [c for c in fallback.COLUMNS if c not in ("table", "controller", "threshold", "tracker_pct")]
    for fb, tr in zip(switched, tracker, strict=True):
        assert fb["tracker_pct"] == 100.0
        assert {c: fb[c] for c in compared} == {c: tr[c] for c in compared}
