"""The gymnasium Env and the batched SB3 VecEnv: checkers, seeding, equivalence, spaces."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vinepaper
from vinepaper.agents.vecenv import VineyardVecEnv
from vinepaper.sim import mdp
from vinepaper.sim.env import VineyardNavEnv, make_task


@pytest.fixture(scope="module")
def syn_task():
    return make_task("synthetic", seed=0)


def test_registered_and_renders(syn_task):
    env = gym.make(vinepaper.ENV_ID, map_source=syn_task, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    assert obs.shape == (407,) and info["segment"].startswith("syn")
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (121 * 4, 121 * 4, 3)
    assert (frame == (220, 30, 30)).all(axis=-1).any()  # the robot is drawn


def test_gymnasium_checker(syn_task):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here, except one:
        # the paper's action space is [-10, 10] N m (eq. 7), not the normalised [-1, 1] it recommends
        warnings.filterwarnings("ignore", message=".*symmetric and normalized")
        check_env(VineyardNavEnv(syn_task), skip_render_check=True)


def test_sb3_checker(syn_task):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized")
        check_env(VineyardNavEnv(syn_task), warn=True)


def test_aerial_task(aerial):
    env = VineyardNavEnv("aerial")
    assert [s.name for s in env.task.segments] == ["A", "B"]
    obs, info = env.reset(seed=3)
    assert info["segment"] in ("A", "B") and env.observation_space.contains(obs)


def test_unknown_map_and_override():
    with pytest.raises(ValueError, match="unknown map"):
        VineyardNavEnv("aerail")
    from vinepaper.config import ConfigError

    with pytest.raises(ConfigError, match="max_step"):
        VineyardNavEnv("synthetic", max_step=10)
    assert VineyardNavEnv("synthetic", max_steps=10).params.max_steps == 10


def rollout(env, seed, n, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-10, 10, 4))
        out.append(np.concatenate([obs, [r, term, trunc]]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_same_seed_same_rollout(syn_task):
    a = rollout(VineyardNavEnv(syn_task), 7, 400)
    b = rollout(VineyardNavEnv(syn_task), 7, 400)
    c = rollout(VineyardNavEnv(syn_task), 8, 400)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)) and len(a) == len(b)
    assert not all(len(x) == len(y) and np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_vecenv_matches_single_envs(syn_task):
    n, seed, steps = 6, 11, 300
    vec = VineyardVecEnv(n, syn_task, seed=seed)
    singles = [VineyardNavEnv(syn_task) for _ in range(n)]
    obs_v = vec.reset()
    obs_s = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(steps):
        a = rng.uniform(-12, 12, (n, 4))
        obs_v, rew_v, done_v, infos = vec.step(a)
        for i, e in enumerate(singles):
            o, r, term, trunc, info = e.step(a[i])
            assert rew_v[i] == np.float32(r)
            assert done_v[i] == (term or trunc)
            for k in mdp.REWARD_TERMS:
                assert vec.last_terms[k][i] == info["rewards"][k]
            if term or trunc:
                n_done += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["end_reason"] == info["end_reason"]
                assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
                o, _ = e.reset()
            np.testing.assert_array_equal(obs_v[i], o)
    assert n_done > 10  # resets were exercised


def test_vecenv_with_sb3():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    env = VecMonitor(VineyardVecEnv(4, "synthetic", seed=0))
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(64)
    assert model.num_timesteps == 64  # one rollout of 16 steps x 4 robots
    changed = [not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True)]
    assert all(changed)  # one update touched every layer


def test_vecenv_seed_api(syn_task):
    vec = VineyardVecEnv(3, syn_task)
    assert vec.seed(5) == [5, 6, 7]
    a = vec.reset()
    vec.seed(5)
    np.testing.assert_array_equal(vec.reset(), a)
    assert not np.array_equal(vec.reset(), a)  # seeds apply once: the next reset draws on
    np.random.seed(3)  # noqa: NPY002  (SB3 seeds from the legacy global generator)
    s = vec.seed()  # like SB3: a seed drawn from numpy's global generator
    assert len(s) == 3 and s[1] == s[0] + 1
    assert len(vec.get_images()) == 3


def test_vecenv_attr_and_method_honour_indices(syn_task):
    vec = VineyardVecEnv(4, syn_task, seed=0)
    assert vec.get_attr("num_envs") == [4, 4, 4, 4]
    assert vec.get_attr("num_envs", indices=[1, 3]) == [4, 4] and vec.get_attr("num_envs", indices=2) == [4]
    with pytest.raises(IndexError, match="robot index 7 out of range: this VecEnv has robots 0-3"):
        vec.get_attr("num_envs", indices=[7])
    vec.set_attr("render_mode", "rgb_array")
    assert vec.get_attr("render_mode", indices=[0]) == ["rgb_array"]
    with pytest.raises(ValueError, match="share 'render_mode'"):
        vec.set_attr("render_mode", None, indices=[0])
    calls = []
    vec.ping = lambda x: calls.append(x) or x * 2
    assert vec.env_method("ping", 21, indices=[0, 2]) == [42, 42] and calls == [21]  # called once, shared
    assert vec.env_method("ping", 1, indices=[]) == [] and calls == [21]
    assert vec.env_is_wrapped(object, indices=[1, 2]) == [False, False]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), scale=st.floats(0.0, 50.0), steps=st.integers(1, 120))
def test_observations_stay_in_space(syn_task, seed, scale, steps):
    env = VineyardNavEnv(syn_task)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.normal(0, scale, 4))
        assert env.observation_space.contains(obs)
        assert np.isfinite(r)
        if term or trunc:
            obs, _ = env.reset()


def test_step_rejects_nan_action(syn_task):
    env = VineyardNavEnv(syn_task)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="non-finite action"):
        env.step(np.array([np.nan, 0, 0, 0]))


# --- gymnasium's front doors (issue 12) ----------------------------------------------------------------------
def test_make_vec_gives_the_native_batched_env_step_for_step_like_single_envs():
    """gymnasium.make_vec returns VineyardVectorEnv (the vector entry point), and it equals a SyncVectorEnv of N
    single envs seeded the same way, with the same autoreset, step for step: observations, rewards,
    terminations, truncations, final observations."""
    import gymnasium

    import vinepaper
    from vinepaper.agents.vecenv import VineyardVectorEnv

    n, kw = 3, {"map_source": "synthetic", "max_steps": 25}
    vec = gymnasium.make_vec(vinepaper.ENV_ID, num_envs=n, **kw)
    assert isinstance(vec.unwrapped, VineyardVectorEnv) and vec.num_envs == n
    ref = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(vinepaper.ENV_ID, **kw) for _ in range(n)],
                                         autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)
    o1, _ = vec.reset(seed=7)
    o2, _ = ref.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(80):
        a = rng.uniform(-10, 10, (n, 4))
        r1, r2 = vec.step(a), ref.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        if r2[3].any() or r2[2].any():
            mask = r2[4]["_final_obs"]
            np.testing.assert_array_equal(r1[4]["_final_obs"], mask)
            for i in np.flatnonzero(mask):
                np.testing.assert_array_equal(r1[4]["final_obs"][i], r2[4]["final_obs"][i])
                assert r1[4]["end_reason"][i] == r2[4]["final_info"]["end_reason"][i]
            ended += int(mask.sum())
    assert ended >= n  # every robot ended at least one episode on the way
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        vec.step(np.zeros(4))


def test_gym_make_with_the_module_prefix_needs_no_import():
    """``gymnasium.make("vinepaper:vinepaper/VineyardNav-v0")`` in a fresh interpreter that never imported
    vinepaper (gymnasium imports the module before the id)."""
    import subprocess
    import sys

    code = ("import sys, gymnasium; assert 'vinepaper' not in sys.modules; "
            "env = gymnasium.make('vinepaper:vinepaper/VineyardNav-v0', map_source='synthetic'); "
            "obs, _ = env.reset(seed=0); print(obs.shape, type(env.unwrapped).__name__)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "(407,) VineyardNavEnv" in r.stdout


def test_record_video_writes_an_episode(tmp_path):
    """gymnasium's RecordVideo (moviepy, in the lock) records an episode of the env as an MP4."""
    import gymnasium
    from gymnasium.wrappers import RecordVideo

    import vinepaper

    env = RecordVideo(gymnasium.make(vinepaper.ENV_ID, map_source="synthetic", render_mode="rgb_array", max_steps=30),
                      str(tmp_path), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert videos[0].read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_without_the_map_offline_make_raises_one_exception_that_says_what_to_do(monkeypatch, tmp_path):
    """No chained network traceback in front of the useful line; the cause is kept for debugging."""
    import traceback

    import gymnasium
    import pooch

    import vinepaper
    from vinepaper import paths
    from vinepaper.sim.terrain import AerialMapUnavailable

    def offline(*a, **k):
        raise ConnectionError("Failed to resolve 'raw.githubusercontent.com'")

    monkeypatch.delenv(paths.AERIAL_MAP_ENV, raising=False)
    monkeypatch.setattr(paths, "AERIAL_MAP_CACHE", tmp_path / "none.jpg")
    monkeypatch.setattr(paths, "aerial_map_path", lambda: tmp_path / "none.jpg")
    monkeypatch.setattr(pooch, "retrieve", offline)
    with pytest.raises(AerialMapUnavailable) as info:
        gymnasium.make(vinepaper.ENV_ID, map_source="aerial")
    exc = info.value
    assert exc.__cause__ is None and exc.__suppress_context__
    assert isinstance(exc.cause, ConnectionError)
    text = "".join(traceback.format_exception(exc))
    assert "During handling" not in text and "direct cause" not in text
    assert "Offline?" in str(exc) and "synthetic" in str(exc)


def test_the_readme_quickstart_ends_as_its_comment_says(aerial_path):
    """The quickstart block of the README, run as written (aerial map) and on the synthetic map (seed 0 and 1)."""
    import re

    from vinepaper import paths

    text = (paths.ROOT / "README.md").read_text()
    code = text.split("## Quickstart (Python)", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    said = re.search(r'print\(info\["end_reason"\]\)\s+# (\w+) \(synthetic map: (\w+); env.reset\(seed=1\): (\w+)\)',
                     code)
    assert said, "the quickstart's comment no longer says how each map's episode ends"
    code = code.replace("frame = env.render()", "")
    for variant, want in ((code, said[1]), (code.replace('map_source="aerial"', 'map_source="synthetic"'), said[2]),
                          (code.replace('map_source="aerial"', 'map_source="synthetic"')
                           .replace("env.reset(seed=0)", "env.reset(seed=1)"), said[3])):
        scope = {}
        exec(compile(variant.replace("print(", "_said = ("), "README", "exec"), scope)  # noqa: S102
        assert scope["info"]["end_reason"] == want
