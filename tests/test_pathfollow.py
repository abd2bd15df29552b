"""Path-conditioned control: the path features on hand-computed cases, a zero residual drives exactly as the
tracker, the residual's bound, and the residual SAC's start (step 0 is the tracker, the critic learns first)."""

import math

import numpy as np
import pytest

from vinepaper.agents.pathfollow import AHEAD_M, N_AHEAD, PATH_DIM, PathFollowEnv, path_features
from vinepaper.planners.tracking import Pursuit, prepare_path, track_path
from vinepaper.sim.env import VineyardNavEnv


def _pursuit(idx, lookahead, torque=(1.0, 2.0, 1.0, 2.0)):
    return Pursuit(np.array(torque), idx, lookahead, 0.0, 0.0, 0.0, 0.0)


def test_path_features_by_hand():
    path, s = prepare_path(np.array([[0.0, 0.0], [10.0, 0.0]]))  # along +x, every 5 cm
    # at the path's start, heading along it: lookahead 0.6 m straight ahead, no errors, points 1..5 m ahead
    f = path_features(np.array([0.0, 0.0, 0.0]), path, s, _pursuit(0, (0.6, 0.0)))
    assert f.shape == (PATH_DIM,)
    np.testing.assert_allclose(f[:4], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[4:4 + 2 * N_AHEAD].reshape(-1, 2),
                               [[AHEAD_M * k / (N_AHEAD * AHEAD_M), 0.0] for k in range(1, N_AHEAD + 1)], atol=1e-12)
    np.testing.assert_allclose(f[-4:], [0.1, 0.2, 0.1, 0.2])
    # 1 m to the path's left (+y), heading +y (pi/2): the path runs to the robot's right, the heading error -pi/2
    f = path_features(np.array([2.0, 1.0, math.pi / 2]), path, s, _pursuit(40, (2.6, 0.0)))
    assert f[2] == pytest.approx(1.0) and f[3] == pytest.approx(-0.5)
    # the lookahead point (2.6, 0) seen from (2, 1) heading +y: 1 m behind the robot and 0.6 m to its right
    np.testing.assert_allclose(f[:2], [-1.0 / 0.6, -0.6 / 0.6], atol=1e-12)
    # near the end the points ahead stop at the path's end
    f = path_features(np.array([9.5, 0.0, 0.0]), path, s, _pursuit(len(path) - 11, (10.0, 0.0)))
    np.testing.assert_allclose(f[4:4 + 2 * N_AHEAD].reshape(-1, 2)[:, 0], 0.5 / (N_AHEAD * AHEAD_M), atol=1e-9)


def test_a_zero_residual_drives_exactly_as_the_tracker():
    env = PathFollowEnv(VineyardNavEnv("synthetic"), "residual")
    obs, info = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape == (407 + PATH_DIM,)
    states, done = [env.env.state.robot[0].copy()], False
    while not done:
        obs, _, term, trunc, step_info = env.step(np.zeros(4))
        np.testing.assert_array_equal(step_info["torque"], step_info["tracker_torque"])
        states.append(env.env.state.robot[0].copy())
        done = term or trunc
    ref = track_path(info["path"], states[0][2], grid=env.grid)
    assert step_info["end_reason"] == "goal" and ref.reached and len(ref.states) == len(states)
    np.testing.assert_array_equal(np.array(states), ref.states)


def test_the_residual_is_bounded_and_the_path_mode_is_the_action_alone():
    env = PathFollowEnv(VineyardNavEnv("synthetic"), "residual", bound=2.0)
    env.reset(seed=1)
    base = env.pursuit.torque
    for a in (np.ones(4), -np.ones(4), 5 * np.ones(4), np.array([0.5, -0.5, 0.25, 0.0])):
        tq = env.torque(a)
        assert (np.abs(tq - base) <= 2.0 + 1e-12).all() and (np.abs(tq) <= 10.0).all()
    np.testing.assert_allclose(env.torque([0.5, -0.5, 0.25, 0.0]), np.clip(base + [1.0, -1.0, 0.5, 0.0], -10, 10))
    with pytest.raises(ValueError, match="finite"):
        env.torque([np.nan, 0, 0, 0])
    path = PathFollowEnv(VineyardNavEnv("synthetic"), "path")
    path.reset(seed=1)
    np.testing.assert_allclose(path.torque([0.5, -0.5, 2.0, 0.0]), [5.0, -5.0, 10.0, 0.0])
    with pytest.raises(ValueError, match="unknown mode"):
        PathFollowEnv(VineyardNavEnv("synthetic"), "pure")
    with pytest.raises(ValueError, match="positive torque"):
        PathFollowEnv(VineyardNavEnv("synthetic"), bound=0.0)


def test_residual_sac_starts_as_the_tracker_and_warms_its_critic_up_first():
    import torch as th

    from vinepaper.agents.residual import ResidualSAC

    env = PathFollowEnv(VineyardNavEnv("synthetic"), "residual")
    model = ResidualSAC("MlpPolicy", env, learning_starts=64, batch_size=32, critic_warmup=10_000, seed=0,
                        policy_kwargs={"net_arch": [32, 32]}, device="cpu")
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(action, np.zeros(4))  # step 0 is the tracker
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    model.learn(160)
    assert model._n_updates > 0
    stored = model.replay_buffer.actions[:64].reshape(64, -1)
    np.testing.assert_array_equal(stored, 0.0)  # the buffer starts with the tracker's own transitions
    assert all(th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))  # not moved yet
    assert not all(th.equal(a, b) for a, b in zip(critic, model.critic.parameters(), strict=True))  # learning
    with pytest.raises(ValueError, match="critic_warmup"):
        ResidualSAC("MlpPolicy", env, critic_warmup=-1)
