"""Hand-computed reward terms, observation layout, and every episode-end condition of the MDP."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vinepaper.sim import mdp, robot, terrain
from vinepaper.sim.mdp import MDPParams, RewardParams
from vinepaper.sim.terrain import MapStack

P = MDPParams()


def world(grid):
    return MapStack([np.asarray(grid, np.float32)])


def one(x, y, theta, goal, v=0.0, params=P):
    s = mdp.reset_state([0], [[x, y]], [goal], [theta], params)
    if v:
        s.robot[0, robot.V] = v
    return s


def test_observation_layout():
    grid = np.random.default_rng(0).uniform(0, 0.9, (60, 60)).astype(np.float32)
    maps = world(grid)
    s = one(2.0, 3.0, 0.4, (4.0, 5.0))
    s.robot[0, robot.V], s.robot[0, robot.OMEGA] = 2.5, -1.0
    o = mdp.observe(s, maps)
    assert o.shape == (1, 407) and o.dtype == np.float32
    e = math.atan2(2.0, 2.0) - 0.4
    np.testing.assert_allclose(o[0, :7], [math.sin(0.4), math.cos(0.4), math.sin(e), math.cos(e), 1.0, 0.5, -0.2],
                               rtol=1e-6)
    np.testing.assert_array_equal(o[0, 7:].reshape(20, 20), terrain.local_window(grid, 2.0, 3.0))


def test_reward_terms_at_rest():
    maps = world(np.zeros((60, 60)))
    s = one(2.0, 2.0, 0.0, (3.0, 3.0))  # goal 45 degrees to the left
    s = replace(s, d_prev=s.d_prev + 0.1)  # pretend the robot was 0.1 m farther last step
    tr = mdp.transition(s, np.zeros((1, 4)), maps)
    d = math.hypot(1.0, 1.0)
    assert tr.terms["distance"][0] == pytest.approx(d)
    assert tr.terms["r_progress"][0] == pytest.approx(100 * 0.1)
    assert tr.terms["r_heading"][0] == pytest.approx(1 - 6 * (1 / 4) ** 2)  # e = pi / 4
    assert tr.terms["r_speed"][0] == 0.0 and tr.terms["r_fin"][0] == 0.0
    assert tr.terms["v_safe"][0] == pytest.approx(2.0)
    assert tr.reward[0] == pytest.approx(10 + 0.625)
    assert not tr.terminated[0] and tr.reason[0] == mdp.NONE


def test_reward_terms_moving_on_rough_ground():
    grid = np.zeros((80, 80), np.float32)
    grid[10:60, 10:60] = 0.5  # T_diff = 0.5 -> v_safe = 1 m/s
    maps = world(grid)
    s = one(3.0, 3.0, 0.0, (6.0, 3.0), v=2.9)
    tr = mdp.transition(s, np.zeros((1, 4)), maps)
    v1 = 2.9 * (1 - 6.0 * 0.05 / 40.0)  # damping only
    x1 = 3.0 + v1 * 0.05
    assert tr.state.robot[0, robot.V] == pytest.approx(v1)
    assert tr.terms["t_diff"][0] == pytest.approx(0.5)
    assert tr.terms["r_speed"][0] == pytest.approx(5 * (v1 - 1.0) ** 2)
    assert tr.terms["r_progress"][0] == pytest.approx(100 * (3.0 - (6.0 - x1)))
    assert tr.terms["r_heading"][0] == pytest.approx(1.0)
    assert tr.reward[0] == pytest.approx(100 * (x1 - 3.0) + 1.0 - 5 * (v1 - 1.0) ** 2)


def test_progress_is_gated_at_3_mps():
    maps = world(np.zeros((200, 60)))
    s = one(2.0, 3.0, 0.0, (15.0, 3.0), v=3.5)
    tr = mdp.transition(s, np.zeros((1, 4)), maps)
    assert tr.state.robot[0, robot.V] > 3.0
    assert tr.terms["r_progress"][0] == 0.0
    assert tr.terms["r_speed"][0] == pytest.approx(5 * (tr.state.robot[0, robot.V] - 2.0) ** 2)


def test_goal():
    maps = world(np.zeros((60, 60)))
    tr = mdp.transition(one(2.0, 2.0, 0.0, (2.2, 2.0)), np.zeros((1, 4)), maps)
    assert tr.reason[0] == mdp.GOAL and tr.terminated[0]
    assert tr.terms["r_fin"][0] == 100.0


def test_collision_and_its_threshold():
    grid = np.zeros((60, 60), np.float32)
    grid[20, 18:22] = 1.0  # four impassable cells in the hitbox around cell (20, 20): no collision
    tr = mdp.transition(one(2.0, 2.0, 0.0, (5.0, 5.0)), np.zeros((1, 4)), world(grid))
    assert tr.reason[0] == mdp.NONE
    grid[21, 20] = 1.0  # the fifth
    tr = mdp.transition(one(2.0, 2.0, 0.0, (5.0, 5.0)), np.zeros((1, 4)), world(grid))
    assert tr.reason[0] == mdp.COLLISION and tr.terms["r_fin"][0] == -500.0
    grid[21, 20] = 0.999  # "exactly 1.0" counts, not "nearly"
    assert mdp.transition(one(2.0, 2.0, 0.0, (5.0, 5.0)), np.zeros((1, 4)), world(grid)).reason[0] == mdp.NONE


def test_collision_beats_goal():
    grid = np.zeros((60, 60), np.float32)
    grid[19:22, 19:22] = 1.0
    tr = mdp.transition(one(2.0, 2.0, 0.0, (2.1, 2.0)), np.zeros((1, 4)), world(grid))
    assert tr.reason[0] == mdp.COLLISION


def test_off_map():
    maps = world(np.zeros((30, 30)))
    tr = mdp.transition(one(0.0, 1.0, math.pi, (2.0, 2.0), v=2.0), np.zeros((1, 4)), maps)
    assert tr.state.robot[0, robot.X] < -0.05  # the cell row is now -1
    assert tr.reason[0] == mdp.OFF_MAP and tr.terms["r_fin"][0] == -500.0


def test_entrapment_after_100_steps():
    maps = world(np.zeros((60, 60)))
    s = one(2.0, 2.0, 0.0, (5.0, 5.0))
    s = replace(s, t=np.array([98]))
    tr = mdp.transition(s, np.zeros((1, 4)), maps)
    assert tr.reason[0] == mdp.NONE  # step 99: too early
    tr = mdp.transition(tr.state, np.zeros((1, 4)), maps)
    assert tr.state.t[0] == 100 and tr.reason[0] == mdp.ENTRAPMENT and tr.terms["r_fin"][0] == -500.0


def test_moving_robot_is_not_trapped():
    maps = world(np.zeros((300, 60)))
    s = one(2.0, 3.0, 0.0, (28.0, 3.0))
    torque = np.full((1, 4), 0.3)
    for _ in range(150):
        tr = mdp.transition(s, torque, maps)
        assert tr.reason[0] == mdp.NONE
        s = tr.state


def test_step_limit_is_a_failure_or_a_truncation():
    maps = world(np.zeros((60, 60)))
    s = replace(one(2.0, 2.0, 0.0, (5.0, 5.0)), t=np.array([P.max_steps - 1]))
    s.history[:] = np.random.default_rng(0).uniform(0, 5, s.history.shape)  # not trapped
    tr = mdp.transition(s, np.zeros((1, 4)), maps)
    assert tr.reason[0] == mdp.STEP_LIMIT and tr.terminated[0] and not tr.truncated[0]
    assert tr.terms["r_fin"][0] == -500.0
    soft = MDPParams(step_limit_is_failure=False)
    tr = mdp.transition(s, np.zeros((1, 4)), maps, soft)
    assert tr.reason[0] == mdp.STEP_LIMIT and tr.truncated[0] and not tr.terminated[0]
    assert tr.terms["r_fin"][0] == 0.0


def test_non_finite_action_raises():
    maps = world(np.zeros((60, 60)))
    with pytest.raises(ValueError, match="non-finite action"):
        mdp.transition(one(2.0, 2.0, 0.0, (5.0, 5.0)), np.array([[0.0, np.nan, 0.0, 0.0]]), maps)
    with pytest.raises(ValueError, match=r"shape \(1, 4\)"):
        mdp.transition(one(2.0, 2.0, 0.0, (5.0, 5.0)), np.zeros((1, 3)), maps)


def test_non_finite_state_ends_the_episode():
    maps = world(np.zeros((60, 60)))
    s = one(2.0, 2.0, 0.0, (5.0, 5.0))
    s.robot[0, robot.OMEGA] = np.inf
    with np.errstate(invalid="ignore"):
        tr = mdp.transition(s, np.zeros((1, 4)), maps)
    assert tr.reason[0] == mdp.NON_FINITE and tr.terminated[0]
    assert np.isfinite(tr.reward).all() and np.isfinite(tr.obs).all()


def test_actions_are_clipped_to_the_motor_limit():
    maps = world(np.zeros((60, 60)))
    s = one(2.0, 2.0, 0.0, (5.0, 5.0))
    a = mdp.transition(s, np.full((1, 4), 10.0), maps, MDPParams(robot=robot.RobotParams(mu=100.0)))
    b = mdp.transition(s, np.full((1, 4), 1e5), maps, MDPParams(robot=robot.RobotParams(mu=100.0)))
    np.testing.assert_array_equal(a.state.robot, b.state.robot)


def test_set_goal_restarts_d0():
    s = one(2.0, 2.0, 0.0, (5.0, 5.0))
    s2 = mdp.set_goal(s, np.array([[2.0, 6.0]]))
    assert s2.d0[0] == pytest.approx(4.0) and s2.d_prev[0] == pytest.approx(4.0)
    assert s.goal[0].tolist() == [5.0, 5.0]  # the input is unchanged


def test_reward_params_reject_unknown_keys():
    from vinepaper.config import ConfigError, from_dict

    with pytest.raises(ConfigError, match="Did you mean 'goal_radius'"):
        from_dict(MDPParams, {"reward": {"goal_radiu": 0.5}})
    assert from_dict(MDPParams, {"reward": {"goal_radius": 0.5}}).reward == RewardParams(goal_radius=0.5)


def test_inplace_gives_the_same_result():
    maps = world(np.random.default_rng(0).uniform(0, 0.9, (80, 80)).astype(np.float32))
    rng = np.random.default_rng(1)
    n = 16
    s = mdp.reset_state(np.zeros(n, int), rng.uniform(2, 6, (n, 2)), rng.uniform(2, 6, (n, 2)),
                        rng.uniform(-3, 3, n))
    s_copy = mdp.NavState(**{k: getattr(s, k).copy() for k in mdp.NavState.__dataclass_fields__})
    for _ in range(60):
        a = rng.uniform(-10, 10, (n, 4))
        t1 = mdp.transition(s, a, maps)
        t2 = mdp.transition(s_copy, a, maps, inplace=True)
        np.testing.assert_array_equal(t1.obs, t2.obs)
        np.testing.assert_array_equal(t1.reward, t2.reward)
        s, s_copy = t1.state, t2.state


def _robots(*rows):
    """``(N, 7)`` robot states from ``(x, y, theta, v)`` rows."""
    r = np.zeros((len(rows), 7))
    for i, (x, y, th, v) in enumerate(rows):
        r[i, robot.X], r[i, robot.Y], r[i, robot.THETA], r[i, robot.V] = x, y, th, v
    return r


def test_lookahead_impassability_by_hand():
    grid = np.zeros((60, 60), np.float32)
    grid[41:, :] = 1.0  # impassable from x = 4.05 m on
    maps = world(grid)
    # ten points every 0.2 m from x = 3.0: cells 32, 34, ..., 50; those from 42 on (five) are impassable
    robots = _robots((3.0, 3.0, 0.0, 1.0), (3.0, 3.0, 0.0, -1.0), (3.0, 3.0, math.pi, 1.0),
                     (5.5, 3.0, math.pi / 2, 1.0), (3.0, 5.5, math.pi / 2, 1.0))
    t = mdp.lookahead_impassability(robots, np.zeros(5, np.int64), maps, 2.0, 10)
    # forward 0.5; backing up looks behind (cells 28..10, free); facing -x likewise; along +y on the band 1.0;
    # along +y near the edge: columns 57, 59 on the map (free), then the padding (eight points, 1.0)
    np.testing.assert_allclose(t, [0.5, 0.0, 0.0, 1.0, 0.8])
    half = mdp.lookahead_impassability(robots[:1], np.zeros(1, np.int64), maps, 1.0, 5)
    assert half[0] == 0.0  # cells 32..40: all before the band


def test_lookahead_safe_speed_term_is_off_by_default_and_adds_w_v_t():
    grid = np.zeros((60, 60), np.float32)
    grid[41:, :] = 1.0
    maps = world(grid)
    s = one(3.0, 3.0, 0.0, (3.0, 5.0), v=2.0)
    plain = mdp.transition(s, np.zeros((1, 4)), maps)
    assert "r_ahead" not in plain.terms  # the paper's reward
    on = MDPParams(reward=RewardParams(lookahead_weight=4.0))
    tr = mdp.transition(s, np.zeros((1, 4)), maps, on)
    v1, x1 = tr.state.robot[0, robot.V], tr.state.robot[0, robot.X]
    cells = np.floor((x1 + 0.2 * np.arange(1, 11)) / 0.1 + 0.5)
    t_ahead = np.mean(cells >= 41)
    assert 0 < t_ahead < 1
    assert tr.terms["t_ahead"][0] == pytest.approx(t_ahead)
    assert tr.terms["r_ahead"][0] == pytest.approx(4.0 * v1 * t_ahead)
    assert tr.reward[0] == pytest.approx(plain.reward[0] - 4.0 * v1 * t_ahead)
    np.testing.assert_array_equal(tr.obs, plain.obs)  # the term changes the reward only
    np.testing.assert_array_equal(tr.state.robot, plain.state.robot)


@pytest.mark.parametrize("bad, message", [({"lookahead_weight": -1.0}, "magnitude"),
                                          ({"lookahead_distance": 3.0}, "padding"),
                                          ({"lookahead_points": 0}, "lookahead_points")])
def test_lookahead_settings_are_checked(bad, message):
    with pytest.raises(ValueError, match=message):
        RewardParams(**bad)
