"""The Python boundary keeps the compiled kernels in bounds: bad reset options, states and actions raise a
clear error (and leave the environment as it was) instead of reading or writing outside an array."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vinepaper.sim import mdp
from vinepaper.sim.env import VineyardNavEnv, make_task


@pytest.fixture(scope="module")
def env():
    return VineyardNavEnv("synthetic")


@pytest.mark.parametrize("map_id", [10**8, -1, 2, 1.5, True, "0", None])
def test_a_map_id_out_of_range_raises_and_leaves_the_env_as_it_was(env, map_id):
    obs, _ = env.reset(seed=0)
    before = env.state
    n = len(env.task.segments)
    with pytest.raises(ValueError, match=rf"map_id must be an integer in 0..{n - 1}"):
        env.reset(options={"map_id": map_id})
    assert env.state is before
    _, reward, *_ = env.step(np.zeros(4))
    assert abs(reward) < 1e3  # the state is the last good one, not a corrupted one


def test_reset_options_are_checked(env):
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['stat'\]"):
        env.reset(options={"stat": [1.0, 1.0]})
    with pytest.raises(TypeError, match="must be a dict"):
        env.reset(options=[("start", [1.0, 1.0])])
    with pytest.raises(ValueError, match="start must be two finite numbers"):
        env.reset(options={"start": [math.nan, 1.0]})
    with pytest.raises(ValueError, match="goal must be two finite numbers"):
        env.reset(options={"goal": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="theta must be a finite heading"):
        env.reset(options={"theta": math.inf})


def test_the_kernels_reject_states_that_do_not_fit(env):
    task = make_task("synthetic")
    p = mdp.MDPParams()
    state = mdp.reset_state([0], [[5.0, 5.0]], [[8.0, 5.0]], [0.0], p)
    with pytest.raises(ValueError, match="entrapment_window 50 but params has 7"):
        mdp.transition(state, np.zeros((1, 4)), task.maps, mdp.MDPParams(entrapment_window=7))
    bad = mdp.NavState(state.robot, np.array([10**8]), state.goal, state.d0, state.d_prev, state.t, state.history)
    for call in (lambda: mdp.observe(bad, task.maps, p), lambda: mdp.transition(bad, np.zeros((1, 4)), task.maps, p)):
        with pytest.raises(ValueError, match="map_id 100000000 is out of range"):
            call()
    neg = mdp.NavState(state.robot, np.array([-1]), state.goal, state.d0, state.d_prev, state.t, state.history)
    with pytest.raises(ValueError, match="map_id -1 is out of range"):
        mdp.observe(neg, task.maps, p)


def test_step_order_and_action_shape_are_enforced():
    env = VineyardNavEnv("synthetic", max_steps=3)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    for bad in (0.0, np.zeros(1), np.zeros((1, 4)), np.zeros(5), "left"):
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(np.zeros(4))
        done = terminated or truncated
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    env.step(np.zeros(4))  # a reset starts a new episode


def test_batched_actions_are_n_by_4_or_one_for_all():
    task = make_task("synthetic")
    p = mdp.MDPParams()
    state = mdp.reset_state([0, 0], [[5.0, 5.0], [6.0, 5.0]], [[8.0, 5.0], [8.0, 6.0]], [0.0, 0.0], p)
    mdp.transition(state, np.ones(4), task.maps, p)  # (4,): the same torques for every robot
    for bad in (1.0, np.ones(2), np.ones((2, 1)), np.ones((1, 4))):
        with pytest.raises(ValueError, match=r"action must have shape \(2, 4\)"):
            mdp.transition(state, bad, task.maps, p)


_value = st.one_of(st.none(), st.booleans(), st.integers(-10**9, 10**9), st.floats(allow_nan=True),
                   st.text(max_size=3), st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3))
_options = st.dictionaries(st.sampled_from(["start", "goal", "map_id", "theta", "speed"]), _value, max_size=4)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(options=_options)
def test_any_reset_options_give_a_clean_error_or_a_sound_episode(env, options):
    env.reset(seed=0)
    before = env.state
    try:
        obs, _ = env.reset(options=options)
    except (ValueError, TypeError) as exc:
        assert str(exc) and env.state is before
        return
    assert obs.shape == (407,) and np.isfinite(obs).all()
    obs, reward, *_ = env.step(np.zeros(4))
    assert np.isfinite(obs).all() and math.isfinite(reward)


@settings(max_examples=40, deadline=None)
@given(built=st.integers(1, 80), used=st.integers(1, 80), max_steps=st.integers(1, 50), n=st.integers(1, 4))
def test_any_parameter_combination_is_consistent_or_refused(built, used, max_steps, n):
    task = make_task("synthetic")
    start = np.tile([[5.0, 5.0]], (n, 1))
    state = mdp.reset_state(np.zeros(n, int), start, start + [3.0, 0.0], np.zeros(n), mdp.MDPParams(
        entrapment_window=built))
    p = mdp.MDPParams(entrapment_window=used, max_steps=max_steps)
    if built != used:
        with pytest.raises(ValueError, match="entrapment_window"):
            mdp.transition(state, np.zeros((n, 4)), task.maps, p)
        return
    for _ in range(3):
        tr = mdp.transition(state, np.full((n, 4), 5.0), task.maps, p)
        assert np.isfinite(tr.reward).all() and np.isfinite(tr.obs).all()
        state = tr.state


@pytest.mark.slow
def test_kernel_and_env_tests_pass_with_numba_bounds_checking(tmp_path):
    """The same tests, the kernels compiled with NUMBA_BOUNDSCHECK=1: an out-of-bounds index fails a test
    (IndexError) instead of corrupting memory."""
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    here = os.path.dirname(__file__)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-m", "not slow",
                        os.path.join(here, "test_mdp.py"), os.path.join(here, "test_env.py"), __file__],
                       env=env, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]


def test_result_files_follow_the_umask(tmp_path):
    from vinepaper.io import write_json, write_text

    old = os.umask(0o027)
    try:
        write_text(tmp_path / "a.md", "x")
        write_json(tmp_path / "b.json", {"x": 1})
    finally:
        os.umask(old)
    for name in ("a.md", "b.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o640, oct((tmp_path / name).stat().st_mode)
