"""The Python boundary keeps the compiled kernels in bounds: bad reset options, states and actions raise a
clear error (and leave the environment as it was) instead of reading or writing outside an array."""

from __future__ import annotations

import math
import os
import re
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


@pytest.mark.parametrize("argv, message", [
    (["--set", "seeds_ppo"], "--set takes KEY=VALUE"),
    (["--set", "fooo=1"], "unknown workflow setting 'fooo'"),
    (["--set", "profile=paper"], "use --profile"),
    (["--set", "train_threads=abc"], "train_threads must be a whole number"),
    (["--set", "seeds_ppo=abc"], "seeds_ppo must be comma-separated seed numbers"),
    (["--set", "seeds_ppx=0"], "unknown algorithm 'ppx'"),
    (["--seeds", "7"], r"seed\(s\) \[7\] are not among profile 'smoke'"),
    (["--seeds", "-1"], r"seed\(s\) \[-1\]"),
    (["--algos", "ppo,sacc"], "unknown algorithm 'sacc'"),
    (["--algos", ","], "algos is empty"),
    (["--cores", "0"], "cores must be a whole number >= 1"),
    (["--profile", "smok"], "Did you mean 'smoke'"),
])
def test_bad_pipeline_requests_get_one_line_before_anything_runs(tmp_path, capsys, argv, message):
    from vinepaper.experiments.cli import main

    base = ["results", "--profile", "smoke", "--map", "synthetic", "--build-dir", str(tmp_path / "b"),
            "--runs-dir", str(tmp_path / "r"), "--figures-dir", str(tmp_path / "f")]
    if "--profile" in argv:
        base = base[:1] + base[3:]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and "Traceback" not in err and "run the same command" not in err, err
    assert not any(tmp_path.iterdir())


def test_a_file_where_a_directory_belongs_is_named(tmp_path, capsys):
    from vinepaper.experiments.cli import main

    (tmp_path / "f").write_text("x")
    assert main(["results", "--profile", "smoke", "--map", "synthetic", "--figures-dir", str(tmp_path / "f")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_reset_routes_off_the_segment_in_collision_or_at_the_goal_are_refused(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="lies off segment"):
        env.reset(options={"start": [1000.0, 1000.0], "map_id": 0})
    with pytest.raises(ValueError, match="goal .* lies off segment"):
        env.reset(options={"goal": [-500.0, 3.0], "map_id": 0})
    grid = env.task.segments[0].map.grid
    r, c = np.argwhere(grid >= 1.0)[0]
    with pytest.raises(ValueError, match="impassable|in collision"):
        env.reset(options={"start": [r * 0.1, c * 0.1], "map_id": 0})
    k, a, b, _ = env.task.sample(np.random.default_rng(0))
    with pytest.raises(ValueError, match="within the goal radius"):
        env.reset(options={"start": a, "goal": a, "map_id": k})
    env.reset(options={"start": a, "goal": b, "map_id": k})  # a route of the task itself is fine
    with pytest.raises(ValueError, match="action must be 4 torques"):
        env.step([True, False, True, False])


def test_bad_constructor_values_are_named():
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.sim.mdp import MDPParams, RewardParams
    from vinepaper.sim.robot import RobotParams
    from vinepaper.sim.terrain import load_passability

    for n in (0, -2, "4", 2.5):
        with pytest.raises(ValueError, match="num_envs"):
            VineyardVecEnv(n, "synthetic")
    for kw, msg in (({"collision_cells": 26}, "collision_cells"), ({"dt": math.inf}, "dt"),
                    ({"resolution": -0.1}, "resolution"), ({"entrapment_distance": -1}, "entrapment_distance"),
                    ({"entrapment_after": -5}, "entrapment_after"), ({"v_norm": 0.0}, "v_norm"),
                    ({"max_steps": "10"}, "expected an integer")):
        with pytest.raises(ValueError, match=msg):
            MDPParams(**kw)
    for kw, msg in (({"goal_radius": 0.0}, "goal_radius"), ({"goal_reward": math.nan}, "goal_reward"),
                    ({"failure_penalty": -500.0}, "failure_penalty")):
        with pytest.raises(ValueError, match=msg):
            RewardParams(**kw)
    for kw, msg in (({"z_cmd": -5.0}, "z_cmd"), ({"eta_drive": 5.0}, "eta_drive"), ({"m": "40"}, "expected a number")):
        with pytest.raises(ValueError, match=msg):
            RobotParams(**kw)
    from vinepaper.config import ConfigError, from_dict

    with pytest.raises(ConfigError, match="MDPParams.robot: expected RobotParams"):
        from_dict(MDPParams, {"robot": "heavy"})
    with pytest.raises(ConfigError, match="setting names must be strings"):
        from_dict(MDPParams, {1: 2})
    with pytest.raises(TypeError, match="must be a file path"):
        load_passability(None)


def test_the_remaining_odd_inputs_are_named():
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.sim.scenarios import ScenarioError, synthetic_segments
    from vinepaper.sim.terrain import MapError, PassabilityMap

    for res in (-1.0, 0.0, math.nan):
        with pytest.raises(MapError, match="resolution must be a positive cell size"):
            PassabilityMap(np.zeros((4, 4)), resolution=res)
    with pytest.raises(MapError, match="not a rectangular 2-D array"):
        PassabilityMap([[0.1, 0.2], [0.3]])
    with pytest.raises(ScenarioError, match="n_segments must be a whole number >= 1"):
        synthetic_segments(n_segments=0)
    with pytest.raises(ValueError, match="task_seed must be a whole number"):
        make_task("synthetic", seed=-1)
    p = mdp.MDPParams()
    with pytest.raises(ValueError, match="start must be finite"):
        mdp.reset_state([0], [[math.nan, 1.0]], [[2.0, 2.0]], [0.0], p)
    with pytest.raises(ValueError, match="3 starts but 3 goals, 2 map ids"):
        mdp.reset_state([0, 0], np.ones((3, 2)), np.ones((3, 2)) * 2, [0.0], p)
    state = mdp.reset_state([0], [[5.0, 5.0]], [[8.0, 5.0]], [0.0], p)
    with pytest.raises(TypeError, match="params must be an MDPParams"):
        mdp.transition(state, np.zeros((1, 4)), make_task("synthetic").maps, {"max_steps": 5})
    with pytest.raises(ValueError, match="set a finite goal"):
        mdp.observe(mdp.set_goal(state, [math.nan, math.nan]), make_task("synthetic").maps, p)
    with pytest.raises(ValueError, match="not a VineyardVecEnv runtime record"):
        VineyardVecEnv(2, "synthetic").set_runtime({})
