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


def test_the_batched_env_is_the_single_env_robot_for_robot():
    """PathVecEnv's robot i is PathFollowEnv reset with seed + i (the same MDP shell underneath): the same
    observations, torques and episode end, step for step, for any actions."""
    from vinepaper.agents.pathfollow import PathVecEnv
    from vinepaper.agents.vecenv import VineyardVecEnv

    vec = PathVecEnv(VineyardVecEnv(2, "synthetic", seed=5), "residual", bound=2.0)
    one = PathFollowEnv(VineyardNavEnv("synthetic"), "residual", bound=2.0)
    obs_v = vec.reset()
    obs_1, _ = one.reset(seed=6)  # robot 1
    assert obs_v.shape == (2, 407 + PATH_DIM) and vec.observation_space.shape == (407 + PATH_DIM,)
    np.testing.assert_array_equal(obs_v[1], obs_1)
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
        obs_v, r_v, done, infos = vec.step(a)
        obs_1, r_1, term, trunc, _ = one.step(a[1])
        if done[1]:
            assert term or trunc
            np.testing.assert_array_equal(infos[1]["terminal_observation"], obs_1)
            break
        np.testing.assert_array_equal(obs_v[1], obs_1)
        assert r_v[1] == np.float32(r_1)
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.full((2, 4), np.nan))


def test_a_path_policy_drives_through_the_one_episode_loop_and_a_zero_residual_follows_the_tracker():
    from vinepaper.agents.pathfollow import PathPolicy
    from vinepaper.experiments import evaluation
    from vinepaper.sim.passability import MapStack

    class Zero:  # a residual policy that always answers 0: the tracker itself
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            assert obs.shape[1] == 407 + PATH_DIM
            return np.zeros((len(obs), 4), np.float32), state

    env = PathFollowEnv(VineyardNavEnv("synthetic"), "residual")
    _, info = env.reset(seed=3)
    grid, path = env.grid, info["path"]
    start, goal, theta = path[0], path[-1], float(env.env.state.robot[0, 2])
    (d,) = evaluation.drive(PathPolicy(Zero(), "residual"), MapStack([grid]), [0], [np.stack([start, goal])],
                            theta0=theta, until="episode")
    ref = track_path(path, theta, grid=grid)
    assert d.finished and ref.reached
    assert abs(len(d.states) - len(ref.states)) <= 2  # the protocol rounds torques to 2^-20 N m: the same drive
    np.testing.assert_allclose(d.states[:40, :2], ref.states[:40, :2], atol=1e-6)
    with pytest.raises(RuntimeError, match="observe_state"):
        PathPolicy(Zero(), "residual").predict(np.zeros((1, 407), np.float32))


def test_path_agents_are_registered_built_on_their_env_and_their_policy_file_says_how_they_act(tmp_path):
    from vinepaper.agents import load_policy, make_agent, save_policy
    from vinepaper.agents.hyper import check_hyper
    from vinepaper.agents.pathfollow import PathPolicy, PathVecEnv
    from vinepaper.agents.registry import agent_spec, path_settings
    from vinepaper.agents.savefile import SaveFileError
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.config import ConfigError

    assert agent_spec("sac_residual").path == "residual" and agent_spec("sac_path").path == "path"
    assert path_settings("sac_residual", {"bound": 2.5}) == ("residual", 2.5) and path_settings("sac") is None
    check_hyper("sac_residual", {"bound": 2.5, "critic_warmup": 0, "batch_size": 64})
    with pytest.raises(ConfigError, match="bound must be in"):
        check_hyper("sac_residual", {"bound": 11.0})
    with pytest.raises(ConfigError, match="no hyperparameter 'bound'"):
        check_hyper("sac_path", {"bound": 2.0})  # the path agent has no residual
    with pytest.raises(TypeError, match="PathVecEnv"):
        make_agent("sac_residual", VineyardVecEnv(2, "synthetic", seed=0))
    env = PathVecEnv(VineyardVecEnv(2, "synthetic", seed=0), "residual", bound=2.5)
    model = make_agent("sac_residual", env, {"bound": 2.5, "buffer_size": 100}, seed=0, device="cpu")
    assert type(model).__name__ == "ResidualSAC" and model.path_settings == ("residual", 2.5)
    f = save_policy(model, tmp_path / "policy.safetensors")
    pol = load_policy("sac_residual", f)
    assert isinstance(pol, PathPolicy) and (pol.mode, pol.bound) == ("residual", 2.5)
    obs = env.reset()
    np.testing.assert_allclose(pol.policy.predict(obs, deterministic=True)[0], 0.0)  # step 0 is the tracker
    from vinepaper.experiments.benchmark import step_time_ms

    assert step_time_ms(pol, n=5) > 0  # timed on a robot it is shown (the tracker's step and features included)
    with pytest.raises(SaveFileError, match="'sac_residual' policy, not 'sac_path'"):
        load_policy("sac_path", f)
    from vinepaper.agents import policyfile

    bare = policyfile._write(tmp_path / "bare.safetensors", "sac_residual", {"policy": model.policy.state_dict()},
                             {"policy_kwargs": policyfile._sb3_policy_kwargs(model.policy)}, 0, 0)
    with pytest.raises(SaveFileError, match="must say how its actions become torques"):
        load_policy("sac_residual", bare)  # a path agent's file without its mode and bound
