"""Agents: the paper's parameter counts, the sequence replay buffer, acting with state, save/load."""

import numpy as np
import pytest
import torch

from vinepaper.agents import ALGOS, SequenceReplayBuffer, load_agent, make_agent, parameter_count
from vinepaper.agents.buffers import encode_window
from vinepaper.agents.vecenv import VineyardVecEnv


def test_parameter_counts_match_the_paper():
    assert round(parameter_count("sac") / 1e6, 2) == 0.96
    assert round(parameter_count("td3") / 1e6, 2) == 1.11
    assert round(parameter_count("ppo") / 1e6, 2) == 0.34
    for algo in ALGOS:
        assert parameter_count(algo) > 100_000
    with pytest.raises(ValueError, match="unknown algorithm 'dqn'"):
        parameter_count("dqn")


def _fill(buf, rng, steps, n, end_prob=0.15):
    """Feed synthetic transitions whose observation encodes (robot, step, episode) for checking."""
    ep = np.zeros(n, int)
    t = np.zeros(n, int)
    for k in range(steps):
        obs = np.zeros((n, 407), np.float32)
        obs[:, 0], obs[:, 1], obs[:, 2] = np.arange(n), k, ep
        obs[:, 7:] = rng.integers(0, 256, (n, 400)) / 255.0
        done = rng.random(n) < end_prob
        trunc = done & (rng.random(n) < 0.3)
        term_obs = {}
        for i in np.flatnonzero(done):
            o = obs[i].copy()
            o[1], o[3] = -1, 1  # marks a terminal observation
            term_obs[i] = o
        buf.add(obs, rng.normal(size=(n, 4)), rng.normal(size=n), done & ~trunc, trunc, term_obs)
        ep[done] += 1
        t[done] = 0
    return buf


@pytest.mark.parametrize("capacity", [4000, 600])  # not full / wrapped around
def test_sequences_never_cross_an_episode(capacity):
    rng = np.random.default_rng(0)
    buf = _fill(SequenceReplayBuffer(capacity, 4, seq_len=10), rng, 1000, 4)
    b = buf.sample(512, rng)
    obs, mask = b.observations.numpy(), b.mask.numpy().astype(bool)
    assert obs.shape == (512, 11, 407) and mask.shape == (512, 10)
    assert mask[:, 0].all()  # the first step always belongs to the window
    for i in range(512):
        valid = np.flatnonzero(mask[i])
        assert (np.diff(valid) == 1).all()  # a contiguous run from the start
        episode = obs[i, 0, 2]
        assert (obs[i, valid, 2] == episode).all() and (obs[i, valid, 0] == obs[i, 0, 0]).all()
        steps = obs[i, valid, 1]
        assert (np.diff(steps) == 1).all()  # consecutive steps of one robot
        k = valid[-1]
        nxt = obs[i, k + 1]
        if b.terminated[i, k]:
            assert nxt[1] == -1 and nxt[3] == 1  # after an episode's last step: its terminal observation
        else:  # the next step of the same episode, or after a time-out its terminal observation
            assert (nxt[1] == steps[-1] + 1 and nxt[2] == episode) or (nxt[1] == -1 and nxt[3] == 1)


def test_windows_start_at_the_episode_start_early_on():
    rng = np.random.default_rng(1)
    buf = _fill(SequenceReplayBuffer(5000, 2, seq_len=10), rng, 600, 2, end_prob=0.05)
    b = buf.sample(2000, rng)
    # a window starts at its episode's start, or else holds a full seq_len of that episode's steps
    first = b.observations[:, 0, :3].numpy()
    starts = buf.episode_step[first[:, 0].astype(int), first[:, 1].astype(int) % buf.size_per_env]
    away_from_head = first[:, 1] < 600 - 12
    full = b.mask.numpy().sum(1) == 10
    assert (full | (starts == 0) | ~away_from_head).all()
    assert (starts == 0).mean() > 0.15 and (starts > 0).mean() > 0.15


def test_compact_storage_is_exact_and_small():
    w = np.arange(256) / np.float32(255.0)
    assert (encode_window(w) == np.arange(256)).all()
    buf = SequenceReplayBuffer(1_000_000, 16)
    assert buf.nbytes() < 0.6e9  # the paper's 10^6 transitions of 407 values: ~0.52 GB
    rng = np.random.default_rng(0)
    small = _fill(SequenceReplayBuffer(2000, 2), rng, 50, 2)
    s = small.sample(8, rng)
    raw = s.observations[:, :, 7:].numpy()
    # windows come back as exactly the 8-bit values that went in
    np.testing.assert_array_equal((np.rint(raw * 255) / np.float32(255)).astype(np.float32), raw)


@pytest.fixture(scope="module")
def vec():
    return VineyardVecEnv(3, "synthetic", seed=0)


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_recurrent_agents_carry_state_and_round_trip(algo, vec, tmp_path):
    model = make_agent(algo, vec, {"batch_size": 4, "buffer_size": 3000, "learning_starts": 60}, seed=0,
                       device="cpu")
    model.learn(150)
    assert model.num_timesteps >= 150 and model._n_updates > 0
    obs = vec.reset()
    a0, s0 = model.predict(obs, None, np.ones(3, bool), deterministic=True)
    a1, s1 = model.predict(obs, s0, np.zeros(3, bool), deterministic=True)
    a1_reset, _ = model.predict(obs, s0, np.ones(3, bool), deterministic=True)
    assert a0.shape == (3, 4) and not np.allclose(a0, a1)  # the state matters
    np.testing.assert_allclose(a0, a1_reset)  # an episode start resets it
    model.save(tmp_path / "m.zip")
    again = load_agent(algo, tmp_path / "m.zip", device="cpu")
    b0, t0 = again.predict(obs, None, np.ones(3, bool), deterministic=True)
    b1, _ = again.predict(obs, t0, np.zeros(3, bool), deterministic=True)
    np.testing.assert_allclose(a0, b0)
    np.testing.assert_allclose(a1, b1)
    single, _ = again.predict(obs[0], None, None, deterministic=True)
    assert single.shape == (4,)
    with pytest.raises(ValueError, match="holds a"):
        load_agent("td3" if algo == "sac" else "sac", tmp_path / "m.zip", device="cpu")


def test_memory_ablation_is_recurrent_sac_without_memory(vec, tmp_path):
    """``sac_nomem``: the same networks and parameter count as recurrent SAC, and an output that depends on the
    current observation only, in acting (the state it is handed is ignored) and over training sequences."""
    assert parameter_count("sac_nomem") == parameter_count("sac")
    hyper = {"batch_size": 4, "buffer_size": 3000, "learning_starts": 60}
    model = make_agent("sac_nomem", vec, hyper, seed=0, device="cpu")
    sac = make_agent("sac", vec, hyper, seed=0, device="cpu")
    assert [p.shape for p in model.actor.parameters()] == [p.shape for p in sac.actor.parameters()]
    model.learn(150)
    assert model._n_updates > 0
    rng = np.random.default_rng(1)
    obs, other = (rng.uniform(0, 1, (3, 407)).astype(np.float32) for _ in range(2))
    a0, s0 = model.predict(obs, None, np.ones(3, bool), deterministic=True)
    _, s_other = model.predict(other, None, np.ones(3, bool), deterministic=True)
    a1, _ = model.predict(obs, s_other, np.zeros(3, bool), deterministic=True)  # after another observation
    np.testing.assert_array_equal(a0, a1)
    seq = torch.as_tensor(rng.uniform(0, 1, (2, 10, 407)), dtype=torch.float32)
    with torch.no_grad():
        whole = model.actor(seq)[0][:, -1]
        alone = model.actor(seq[:, -1:])[0][:, 0]
        q_whole = model.critics[0](seq, torch.zeros(2, 10, 4))[0][:, -1]
        q_alone = model.critics[0](seq[:, -1:], torch.zeros(2, 1, 4))[0][:, 0]
    torch.testing.assert_close(whole, alone)
    torch.testing.assert_close(q_whole, q_alone)
    sac.actor.load_state_dict(model.actor.state_dict())  # the same weights with memory: the past matters
    b0, _ = sac.predict(obs, None, np.ones(3, bool), deterministic=True)
    b1, _ = sac.predict(obs, s_other, np.zeros(3, bool), deterministic=True)
    np.testing.assert_allclose(a0, b0, rtol=1e-5, atol=1e-5)
    assert not np.allclose(b0, b1)
    from vinepaper.agents import save_policy
    from vinepaper.agents.policyfile import read_policy

    save_policy(model, tmp_path / "policy.safetensors")
    again = read_policy("sac_nomem", tmp_path / "policy.safetensors", device="cpu")
    c1, _ = again.predict(obs, None, np.zeros(3, bool), deterministic=True)
    np.testing.assert_allclose(c1, a0, rtol=1e-5, atol=1e-5)
    assert not again.actor.body.memory


def test_sac_actions_stay_within_the_torque_limit(vec):
    model = make_agent("sac", vec, {"learning_starts": 0, "batch_size": 2, "buffer_size": 1000}, device="cpu")
    obs = np.random.default_rng(0).normal(0, 5, (64, 407)).astype(np.float32)
    a, _ = model.predict(obs, None, None, deterministic=False)
    assert np.abs(a).max() <= 10.0


def test_td3_scales_by_20_and_decays_its_noise(vec):
    model = make_agent("td3", vec, {"learning_starts": 0}, device="cpu")
    assert model.actor.scale == 20.0
    assert model.noise_std == 0.5
    n = vec.num_envs
    model.num_timesteps = 69_315 * n  # ln 2 / 1e-5 steps of each robot: half the initial noise
    assert model.noise_std == pytest.approx(0.25, rel=1e-4)
    model.num_timesteps = 10**6 * n
    assert model.noise_std == 0.05


def test_td3_actor_scale_is_a_setting(vec):
    model = make_agent("td3", vec, {"learning_starts": 0, "actor_scale": 10.0}, device="cpu")
    obs = np.random.default_rng(0).normal(0, 50, (64, 407)).astype(np.float32)
    a, _ = model.predict(obs, None, None, deterministic=True)
    assert model.actor.scale == 10.0 and np.abs(a).max() <= 10.0


def test_unknown_hyperparameter_is_rejected(vec):
    from vinepaper.config import ConfigError

    with pytest.raises(ConfigError, match="batch_siz"):
        make_agent("sac", vec, {"batch_siz": 3})
    with pytest.raises(TypeError):
        make_agent("ppo", vec, {"n_epoch": 3})


def test_device_auto_picks_cpu_here(vec):
    model = make_agent("sac", vec, {"buffer_size": 1000}, device="auto")
    assert model.device == torch.device("cuda" if torch.cuda.is_available() else "cpu")


def test_tracker_warmup_drives_the_robots_to_their_goals(tmp_path):
    """The demonstrations of the TD3 variant: W-A* + pure pursuit on each robot's drawn route reach the goal."""
    from collections import Counter

    from vinepaper.agents.demos import TrackerWarmup
    from vinepaper.agents.factory import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(4, "synthetic", seed=0)
    model = make_agent("td3", env, {"batch_size": 4, "buffer_size": 5000, "learning_starts": 3000,
                                    "warmup": "tracker"}, seed=0, device="cpu")
    assert isinstance(model.warmup_policy, TrackerWarmup)  # make_agent builds what warmup="tracker" means
    model.warmup_policy = None
    with pytest.raises(ValueError, match="needs a warm-up policy"):
        model.learn(8)
    model.warmup_policy = TrackerWarmup()
    td3_bc = make_agent("td3_bc", env, {"batch_size": 4, "buffer_size": 5000}, seed=0, device="cpu")
    assert isinstance(td3_bc.warmup_policy, TrackerWarmup) and td3_bc.config.bc_weight > 0
    assert make_agent("td3", env, {"batch_size": 4, "buffer_size": 5000}, seed=0, device="cpu").warmup_policy is None
    from vinepaper.agents.agentfile import load_agent

    saved = td3_bc.save(tmp_path / "td3_bc")  # a resumed run inside the warm-up goes on with its demonstrator
    assert isinstance(load_agent("td3_bc", saved, env=env, device="cpu").warmup_policy, TrackerWarmup)
    ends = Counter()
    from stable_baselines3.common.callbacks import BaseCallback

    class Ends(BaseCallback):
        def _on_step(self):
            for i in np.flatnonzero(self.locals["dones"]):
                ends[self.locals["infos"][i]["end_reason"]] += 1
            return True

    model.learn(2000, callback=Ends())
    assert model.warmup_policy.failed == 0 and sum(ends.values()) >= 4
    # random torques reach no goal here; the tracker reaches most (the rest graze synthetic obstacles: A* may pass
    # beside impassable cells that the 5 x 5 hitbox touches)
    assert ends["goal"] >= 0.5 * sum(ends.values()), ends
    with pytest.raises(ValueError, match="warmup must be 'random' or 'tracker'"):
        make_agent("td3", env, {"warmup": "expert"})


@pytest.mark.slow
def test_td3_bc_term_pulls_the_actor_toward_the_demonstrations():
    """With bc_weight the actor's loss has an imitation term on the warm-up's steps; it falls as the actor learns."""
    from vinepaper.agents.demos import TrackerWarmup
    from vinepaper.agents.factory import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(4, "synthetic", seed=0)
    model = make_agent("td3", env, {"batch_size": 16, "buffer_size": 20000, "learning_starts": 2000,
                                    "warmup": "tracker", "bc_weight": 0.4, "policy_delay": 1}, seed=0, device="cpu")
    model.warmup_policy = TrackerWarmup()
    model.learn(2000)  # the warm-up only: every stored step is a demonstration
    batch = model.buffer.sample(16, model.rng)
    assert batch.slots.shape == batch.mask.shape and int(batch.slots.max()) < 2000 // 4
    first = model._update(batch)["bc_loss"]
    for _ in range(150):
        last = model._update(model.buffer.sample(16, model.rng))["bc_loss"]
    assert first > 0 and last < 0.5 * first, (first, last)
    with pytest.raises(ValueError, match="bc_weight must be >= 0"):
        make_agent("td3", env, {"bc_weight": -1.0})


@pytest.mark.slow
def test_td3_bc_batch_draws_demonstrations_only():
    """bc_batch samples its imitation mini-batch from the warm-up's slots, however full the buffer is."""
    from vinepaper.agents.demos import TrackerWarmup
    from vinepaper.agents.factory import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(4, "synthetic", seed=0)
    model = make_agent("td3", env, {"batch_size": 8, "buffer_size": 20000, "learning_starts": 400,
                                    "warmup": "tracker", "bc_weight": 1.0, "bc_batch": 8}, seed=0, device="cpu")
    model.warmup_policy = TrackerWarmup()
    model.learn(1200)  # 400 demonstration steps, then 800 of the actor's own
    d = model.buffer.sample(64, model.rng, first=100)
    assert int(d.slots.max()) < 100 and int(model.buffer.sample(64, model.rng).slots.max()) >= 100
    calls, sample = [], model.buffer.sample
    model.buffer.sample = lambda n, rng, first=None: calls.append(first) or sample(n, rng, first)
    model._n_updates = 0  # the policy delay's clock: an actor update comes next
    assert "bc_loss" in model._update(sample(8, model.rng)) and calls == [400 // 4]
    with pytest.raises(ValueError, match="bc_batch needs demonstrations"):
        make_agent("td3", env, {"bc_batch": 8})
    with pytest.raises(ValueError, match="bc_batch must be >= 0"):
        make_agent("td3", env, {"bc_batch": -1, "bc_weight": 1.0, "warmup": "tracker"})


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_bf16_updates_are_finite_deterministic_and_keep_float32_weights(algo):
    import torch

    from vinepaper.agents.factory import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    def run():
        env = VineyardVecEnv(4, "synthetic", seed=0)
        m = make_agent(algo, env, {"batch_size": 8, "buffer_size": 5000, "learning_starts": 100,
                                   "precision": "bf16"}, seed=0, device="cpu")
        m.learn(140)  # ten updates: bf16 is emulated (slow) on CPUs without it
        return m, m._update(m.buffer.sample(8, m.rng))

    a, stats = run()
    b, _ = run()
    assert all(np.isfinite(v) for v in stats.values())
    assert all(p.dtype == torch.float32 for p in a.actor.parameters())
    assert all(torch.equal(p, q) for p, q in zip(a.actor.parameters(), b.actor.parameters(), strict=True))
    with pytest.raises(ValueError, match="precision must be 'fp32' or 'bf16'"):
        make_agent(algo, VineyardVecEnv(2, "synthetic", seed=0), {"precision": "fp16"})


@pytest.mark.parametrize("algo, hyper, message", [
    ("ppo", {"n_epochs": "10"}, "n_epochs must be a whole number"),
    ("ppo", {"n_epochs": 0}, "n_epochs must be >= 1"),
    ("ppo", {"gamma": 2.0}, r"gamma must be in \(0.0, 1.0\]"),
    ("ppo", {"horizon": -100}, "horizon must be >= 2"),
    ("ppo", {"clip_range": -0.2}, "clip_range must be > 0.0"),
    ("sac", {"batch_size": 0}, "batch_size must be >= 1"),
    ("sac", {"seq_len": 0}, "seq_len must be >= 1"),
    ("sac", {"gamma": 1.5}, r"gamma must be in \(0.0, 1.0\]"),
    ("sac", {"tau": 2.0}, r"tau must be in"),
    ("sac", {"learning_starts": -5}, "learning_starts must be >= 0"),
    ("td3", {"learning_rate": -1.0}, "learning_rate must be a positive"),
    ("td3", {"batch_size": "32"}, "OffPolicyConfig.batch_size: expected an integer"),
    ("sac_ff", {"buffer_size": "big"}, "buffer_size must be a whole number"),
])
def test_hyperparameters_out_of_range_are_named(vec, algo, hyper, message):
    from vinepaper.agents.factory import make_agent

    with pytest.raises(ValueError, match=message):
        make_agent(algo, vec, hyper)


def test_make_agent_names_a_wrong_env_hyper_or_seed(vec):
    from vinepaper.agents.factory import make_agent

    with pytest.raises(TypeError, match="env must be an SB3 VecEnv"):
        make_agent("ppo", None)
    with pytest.raises(TypeError, match="hyper must be a dict"):
        make_agent("ppo", vec, [1, 2])
    with pytest.raises(ValueError, match="seed must be a whole number"):
        make_agent("ppo", vec, {}, seed="abc")


def test_the_labelled_td3_variant_is_its_own_algorithm_with_its_departures(vec, tmp_path):
    from vinepaper.agents import load_policy, save_policy
    from vinepaper.agents.factory import make_agent

    paper = make_agent("td3", vec, {"buffer_size": 100})
    variant = make_agent("td3_bc", vec, {"buffer_size": 100})
    assert (paper.config.warmup, paper.config.bc_weight, paper.config.learning_starts) == ("random", 0.0, 5000)
    cfg = variant.config
    assert (cfg.warmup, cfg.bc_weight, cfg.bc_batch, cfg.learning_starts) == ("tracker", 2.5, 32, 100_000)
    assert (cfg.actor_scale, cfg.noise_std, cfg.batch_size) == (paper.config.actor_scale, paper.config.noise_std,
                                                                 paper.config.batch_size)
    save_policy(variant, tmp_path / "p.safetensors")
    assert load_policy("td3_bc", tmp_path / "p.safetensors").algo == "td3_bc"
    with pytest.raises(ValueError, match="holds a 'td3_bc' policy, not 'td3'"):
        load_policy("td3", tmp_path / "p.safetensors")


# --- the recurrent agents behave like SB3 algorithms (issue 12) ------------------------------------------------
TINY = {"learning_starts": 30, "batch_size": 4, "seq_len": 4, "buffer_size": 500, "train_freq": 4}


def test_recurrent_agents_take_a_gym_env_and_sb3s_callbacks(tmp_path):
    """A plain ``gymnasium.make`` env is wrapped (Monitor + DummyVecEnv) as SB3 does; SB3's EvalCallback and
    CheckpointCallback run inside learn(), and what they save loads and acts like the agent."""
    import gymnasium
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    import vinepaper
    from vinepaper.agents.recurrent import RecurrentSAC
    from vinepaper.agents.registry import OffPolicyConfig

    def make():
        return gymnasium.make(vinepaper.ENV_ID, map_source="synthetic", max_steps=30)

    model = RecurrentSAC(make(), OffPolicyConfig(**TINY), seed=0)
    assert model.n_envs == 1 and model.get_vec_normalize_env() is None
    ev = EvalCallback(make(), eval_freq=40, n_eval_episodes=1, best_model_save_path=str(tmp_path), verbose=0)
    ck = CheckpointCallback(save_freq=40, save_path=str(tmp_path), name_prefix="sac")
    model.learn(80, callback=[ev, ck])
    assert np.isfinite(ev.last_mean_reward) and np.isfinite(ev.best_mean_reward) and ev.n_calls == 80
    # vinepaper's files are safetensors whatever SB3 names them: no ".zip" that SB3 could not read
    assert (tmp_path / "best_model.safetensors").exists() and (tmp_path / "sac_80_steps.safetensors").exists()
    assert not list(tmp_path.glob("*.zip")) and not (tmp_path / "best_model").exists()
    loaded = RecurrentSAC.load(tmp_path / "sac_80_steps.zip")  # the name SB3's callback asked for still loads
    obs = make().reset(seed=3)[0]
    a, _ = model.predict(obs, deterministic=True)
    b, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match="gymnasium env, an env id or an SB3 VecEnv"):
        RecurrentSAC(object(), OffPolicyConfig(**TINY))
    # SB3's habit: hyperparameters as keywords, over the config's
    kw = RecurrentSAC(make(), OffPolicyConfig(**TINY), learning_starts=10, gamma=0.9)
    assert (kw.config.learning_starts, kw.config.gamma, kw.config.batch_size) == (10, 0.9, 4)
    assert RecurrentSAC(make(), **TINY).config.seq_len == 4
    with pytest.raises(Exception, match="learning_start"):
        RecurrentSAC(make(), learning_start=10)


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_progress_bar_counts_the_run_across_learn_calls(algo, vec):
    """Two learn() calls: the bar ends at the run's steps out of the run's total each time (SB3's own bar shows
    300/-500 on a recurrent agent's second call)."""
    from vinepaper.agents.progress import ProgressBar

    hyper = TINY if algo == "sac" else {"horizon": 64, "batch_size": 32, "n_epochs": 1}
    model = make_agent(algo, vec, hyper, seed=0)
    n = 64 if algo == "ppo" else 40
    bar = ProgressBar()
    model.learn(n, callback=bar, reset_num_timesteps=False)
    first = bar.last
    model.learn(n, callback=bar, reset_num_timesteps=False)
    assert first[0] == first[1] > 0
    assert bar.last == (model.num_timesteps, model.num_timesteps) and bar.last[0] > first[0]


@pytest.mark.parametrize("net", ["sac", "td3"])
def test_one_actor_pass_over_l_plus_1_steps_holds_the_pass_over_l(net):
    """Recurrent SAC's update runs its actor once over o_0 .. o_L and takes positions 0..L-1 for the policy loss:
    exact only while the actor is causal and starts from a zero state."""
    from vinepaper.agents.networks import SACActor, TD3Actor

    torch.manual_seed(0)
    actor = SACActor() if net == "sac" else TD3Actor()
    obs = torch.rand(5, 11, 407)
    long, short = actor(obs)[0], actor(obs[:, :10].contiguous())[0]
    torch.testing.assert_close(long[:, :10], short, rtol=1e-5, atol=1e-6)
    assert not torch.allclose(long[:, 1:], short)  # a shifted window is another input


def test_target_update_is_sb3s_polyak_update():
    from stable_baselines3.common.utils import polyak_update

    from vinepaper.agents.common import _polyak
    from vinepaper.agents.networks import SACCritic

    torch.manual_seed(0)
    net, a, b = SACCritic(), SACCritic(), SACCritic()
    b.load_state_dict(a.state_dict())
    _polyak(net, a, 0.005)
    polyak_update(net.parameters(), b.parameters(), 0.005)
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))
    assert not torch.equal(next(a.parameters()), next(SACCritic().parameters()))


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_updates_are_deterministic_and_resume_from_an_old_optimiser_state(algo, tmp_path):
    """Same seed, same numbers (fused Adam included); a save from before fused Adam (``fused`` unset in its
    optimiser state) loads and keeps training."""
    def run():
        env = VineyardVecEnv(4, "synthetic", seed=0)
        m = make_agent(algo, env, {"batch_size": 8, "buffer_size": 5000, "learning_starts": 200}, seed=0,
                       device="cpu")
        m.learn(400)
        return m

    a, b = run(), run()
    assert all(torch.equal(p, q) for p, q in zip(a.critics.parameters(), b.critics.parameters(), strict=True))
    assert a.critic_opt.param_groups[0]["fused"] is True
    a.critic_opt = torch.optim.Adam(a.critics.parameters(), lr=a.config.learning_rate)  # as checkpoints were
    a.critic_opt.step()
    a.save(tmp_path / "agent.safetensors")
    c = load_agent(algo, tmp_path / "agent.safetensors", env=VineyardVecEnv(4, "synthetic", seed=0))
    assert not c.critic_opt.param_groups[0]["fused"]
    before = [p.clone() for p in c.critics.parameters()]
    c.learn(200)
    assert not all(torch.equal(p, q) for p, q in zip(before, c.critics.parameters(), strict=True))


@pytest.mark.parametrize("isa, warns", [("AVX2", True), ("AMX", False)])
def test_bf16_on_a_cpu_without_native_bf16_warns_once(monkeypatch, isa, warns):
    import warnings

    from vinepaper import provenance
    from vinepaper.agents import common, recurrent
    from vinepaper.agents.registry import OffPolicyConfig

    monkeypatch.setattr(provenance, "cpu", lambda: {"model": "x", "isa": isa, "cores": 2})
    common._warn_if_bf16_emulated.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            recurrent.RecurrentSAC(None, OffPolicyConfig(precision="bf16"), device="cpu")
        recurrent.RecurrentSAC(None, OffPolicyConfig(), device="cpu")
    mine = [w for w in caught if "native bfloat16" in str(w.message)]
    assert len(mine) == (1 if warns else 0)
    if warns:
        assert isa in str(mine[0].message) and mine[0].category is RuntimeWarning
    common._warn_if_bf16_emulated.cache_clear()
