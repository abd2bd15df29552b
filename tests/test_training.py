"""Training runs: what a run writes, determinism, resuming, the command line."""

import csv
import dataclasses
import json
import os
import subprocess
import sys

import pytest

from vinepaper.agents import ALGOS
from vinepaper.experiments.training import POLICY_FILE, TrainArgs, model_file, train


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def _args(tmp_path, algo, **kw):
    return TrainArgs(algo=algo, seed=kw.pop("seed", 0), profile="smoke", map_source="synthetic",
                     runs_dir=str(tmp_path), progress_bar=False, **kw)


@pytest.mark.slow
def test_a_run_writes_everything(tmp_path):
    run = train(_args(tmp_path, "ppo"))
    for name in ("config.json", "versions.json", "episodes.csv", "eval.csv", "model.safetensors",
                 "best_model.safetensors", "summary.json", "checkpoints/state.json", "policy.safetensors"):
        assert (run / name).exists(), name
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == sorted([state["checkpoint"], "state.json"])
    assert not list(run.rglob("*.zip")) and not list(run.rglob("*.pkl"))  # nothing pickle-based
    assert list((run / "tb").glob("events.out.tfevents.*"))
    config = json.loads((run / "config.json").read_text())
    assert config["profile"] == "smoke" and config["args"]["algo"] == "ppo" and config["n_envs"] == 4
    versions = json.loads((run / "versions.json").read_text())
    assert {"python", "torch", "stable_baselines3", "vinepaper", "git_commit"} <= set(versions)
    rows = _rows(run / "episodes.csv")
    assert rows[0] == ["episode", "timesteps", "robot", "return", "length", "success", "end_reason"]
    assert [int(r[0]) for r in rows[1:]] == list(range(len(rows) - 1)) and len(rows) > 5


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_same_seed_same_episode_log(tmp_path, algo):
    steps = 1024 if algo == "ppo" else 700
    a = train(_args(tmp_path / "a", algo, total_timesteps=steps))
    b = train(_args(tmp_path / "b", algo, total_timesteps=steps))
    c = train(_args(tmp_path / "c", algo, seed=1, total_timesteps=steps))
    assert _rows(a / "episodes.csv") == _rows(b / "episodes.csv")
    assert _rows(a / "episodes.csv") != _rows(c / "episodes.csv")


@pytest.mark.slow
def test_resume_loses_and_duplicates_nothing(tmp_path):
    first = train(_args(tmp_path, "sac", total_timesteps=800))
    state = json.loads((first / "checkpoints" / "state.json").read_text())
    n_at_checkpoint = state["episodes"]
    # an interruption after the checkpoint: episodes logged that the checkpoint never saw
    with open(first / "episodes.csv", "a", newline="") as fh:
        csv.writer(fh).writerows([[n_at_checkpoint + k, 999, 0, -1, 1, 0, "collision"] for k in range(3)])
    again = train(_args(tmp_path, "sac", total_timesteps=1400))
    assert again == first
    rows = _rows(again / "episodes.csv")[1:]
    assert [int(r[0]) for r in rows] == list(range(len(rows)))
    assert all(r[1] != "999" for r in rows)  # the unseen rows were dropped, not duplicated
    assert len(rows) > n_at_checkpoint
    assert json.loads((again / "summary.json").read_text())["timesteps"] >= 1400


@pytest.mark.slow
@pytest.mark.parametrize("algo", [a for a in ALGOS if a not in ("ppo", "sac")])
def test_every_algorithm_trains_at_smoke_size(tmp_path, algo):
    run = train(_args(tmp_path, algo, total_timesteps=600))
    assert (run / model_file(algo, "model")).exists() and len(_rows(run / "episodes.csv")) > 1


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown algorithm 'ddpg'"):
        train(_args(tmp_path, "ddpg"))
    with pytest.raises(ValueError, match="unknown profile 'huge'"):
        train(TrainArgs(algo="ppo", profile="huge", runs_dir=str(tmp_path)))
    from vinepaper.config import ConfigError

    with pytest.raises(ConfigError, match="sed"):
        train(_args(tmp_path, "ppo"), sed=3)


@pytest.mark.slow
def test_command_line(tmp_path, capsys):
    from vinepaper.experiments.cli import main

    assert main(["train", "--algo", "td3", "--seed", "2", "--profile", "smoke", "--map", "synthetic",
                 "--runs-dir", str(tmp_path), "--no-progress-bar", "--total-timesteps", "600"]) == 0
    assert "td3-seed2" in capsys.readouterr().out
    assert (tmp_path / "smoke" / "td3-seed2" / "model.safetensors").exists()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_published_weights_act_like_the_best_model_and_install_as_a_run(tmp_path, algo):
    import numpy as np

    from vinepaper.agents import load_agent, load_policy
    from vinepaper.analysis.results import read_episodes
    from vinepaper.experiments.training import train_or_install

    run = train(_args(tmp_path / "a", algo, total_timesteps=1024 if algo == "ppo" else 700))
    best = load_agent(algo, run / model_file(algo, "best_model"), device="cpu")
    pol = load_policy(algo, run / POLICY_FILE, device="cpu", dtype="float32")  # the weights as trained
    obs = np.random.default_rng(0).normal(0, 1, (5, 407)).astype(np.float32)
    starts = np.ones(5, bool)
    np.testing.assert_array_equal(best.predict(obs, None, starts, deterministic=True)[0],
                                  pol.predict(obs, None, starts, deterministic=True)[0])
    assert (run / POLICY_FILE).stat().st_size < (run / model_file(algo, "model")).stat().st_size
    from vinepaper.experiments.cli import main

    pre = str(tmp_path / "pre")
    assert main(["publish", "--profile", "smoke", "--runs-dir", str(tmp_path / "a"), "--to", pre]) == 0
    dst = tmp_path / "pre" / "smoke" / f"{algo}-seed0"
    assert (dst / "episodes.csv.gz").exists() and not (dst / "checkpoints").exists()
    first = {f.name: f.read_bytes() for f in dst.iterdir()}
    assert main(["publish", "--profile", "smoke", "--runs-dir", str(tmp_path / "a"), "--to", pre]) == 0
    assert {f.name: f.read_bytes() for f in dst.iterdir()} == first  # republishing writes the same bytes
    args = _args(tmp_path / "b", algo)
    got = train_or_install(args, use_pretrained=True, pretrained_root=tmp_path / "pre")
    assert read_episodes(got).equals(read_episodes(run))
    assert (got / POLICY_FILE).read_bytes() == (run / POLICY_FILE).read_bytes()
    assert not (got / "checkpoints").exists()  # installed, not trained
    if algo == "sac":  # weights only cannot go on training
        with pytest.raises(ValueError, match="only a policy's weights"):
            load_agent(algo, got / POLICY_FILE, env=object())


def test_every_profile_loads_and_a_typo_is_named(tmp_path):
    import json as _json

    from vinepaper.config import ConfigError
    from vinepaper.profiles import Profile, load_profile, profile_names

    for name in profile_names():
        prof = load_profile(name)
        assert isinstance(prof, Profile) and prof.name == name and prof.algos
        prof.reward_params()  # every profile's reward settings are valid
    quick = load_profile("quick")
    assert quick.seeds == tuple(range(10)) and quick.budget("sac").total_timesteps == 800_000
    assert quick.budget("sac").hyper["batch_size"] == 32
    with pytest.raises(ConfigError, match="gives 'td3_ff' no budget; it trains td3"):
        load_profile("quick-td3-x10").budget("td3_ff")
    base = {"seeds": [0], "eval_every": 10, "checkpoint_every": 10}
    bad = tmp_path / "p.json"
    bad.write_text(_json.dumps({"x": {**base, "algos": {"ppo": {"total_timestep": 5}}}}))
    with pytest.raises(ConfigError, match="unknown setting 'total_timestep'. Did you mean 'total_timesteps'"):
        load_profile("x", bad)
    bad.write_text(_json.dumps({"x": {**base, "seed": [0], "algos": {"ppo": {"total_timesteps": 5}}}}))
    with pytest.raises(ConfigError, match="unknown setting 'seed'. Did you mean 'seeds'"):
        load_profile("x", bad)
    bad.write_text(_json.dumps({"x": {**base, "algos": {"pp0": {"total_timesteps": 5}}}}))
    with pytest.raises(ConfigError, match="unknown algorithm 'pp0'"):
        load_profile("x", bad)
    bad.write_text(_json.dumps({"x": {**base, "algos": {"ppo": {"total_timesteps": 0}}}}))
    with pytest.raises(ConfigError, match="total_timesteps must be a positive integer"):
        load_profile("x", bad)
    with pytest.raises(ConfigError, match="unknown profile 'quik'. Did you mean 'quick'"):
        load_profile("quik")


@pytest.mark.slow
def test_a_profile_switches_the_lookahead_reward_on_and_the_run_records_it(tmp_path):
    from vinepaper.config import ConfigError
    from vinepaper.profiles import load_profile

    prof = load_profile("quick-safespeed")
    assert prof.reward_params().lookahead_weight == 4.0 and load_profile("quick").reward_params().lookahead_weight == 0
    bad = tmp_path / "p.json"
    base = {"seeds": [0], "eval_every": 10, "checkpoint_every": 10, "algos": {"ppo": {"total_timesteps": 5}}}
    bad.write_text(json.dumps({"x": {**base, "reward": {"lookahed_weight": 1.0}}}))
    with pytest.raises(ConfigError, match="unknown setting 'lookahed_weight'. Did you mean 'lookahead_weight'"):
        load_profile("x", bad).reward_params()
    bad.write_text(json.dumps({"x": {**base, "reward": {"lookahead_distance": 5.0}}}))
    with pytest.raises(ConfigError, match="profile 'x': reward: .*padding"):
        load_profile("x", bad).reward_params()
    run = train(TrainArgs(algo="sac", profile="quick-safespeed", map_source="synthetic", runs_dir=str(tmp_path),
                          progress_bar=False, total_timesteps=300, n_envs=2,
                          hyper={"buffer_size": 2000, "batch_size": 4, "learning_starts": 100}))
    config = json.loads((run / "config.json").read_text())
    assert config["mdp"]["reward"]["lookahead_weight"] == 4.0
    assert config["profile_spec"]["reward"]["lookahead_weight"] == 4.0
    assert len(_rows(run / "episodes.csv")) > 1


def test_threads_are_set_for_the_run(monkeypatch):
    import torch

    from vinepaper.experiments.training import available_cores, set_threads

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):  # restored after the test
        monkeypatch.delenv(var, raising=False)
    before = torch.get_num_threads()
    try:
        assert set_threads(1) == 1 and torch.get_num_threads() == 1 and os.environ["OMP_NUM_THREADS"] == "1"
        assert set_threads(None) == 1  # $OMP_NUM_THREADS, set by the call before
        del os.environ["OMP_NUM_THREADS"]
        assert set_threads(None) == available_cores() == torch.get_num_threads()
        with pytest.raises(ValueError, match="threads must be >= 1, got 0"):
            set_threads(0)
    finally:
        torch.set_num_threads(before)


def test_setting_threads_leaves_numba_able_to_compile(tmp_path):
    """numba sizes its pool from $NUMBA_NUM_THREADS once and re-reads it at every compilation: a run that sets
    fewer threads than the pool has must still compile a kernel it has not cached (a fresh clone's first run)."""
    code = ("import numba\n"
            "from vinepaper.experiments.training import set_threads\n"
            "numba.njit(lambda x: x + 1)(1)\n"  # the pool is launched
            "assert set_threads(1) == 1 and numba.get_num_threads() == 1\n"
            "assert numba.njit(lambda x: x + 2)(1) == 3\n"  # a compilation after the change
            "print('compiled')\n")
    env = {**os.environ, "NUMBA_NUM_THREADS": "2", "NUMBA_CACHE_DIR": str(tmp_path)}
    env.pop("OMP_NUM_THREADS", None)
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "compiled" in done.stdout, done.stderr[-2000:]


@pytest.mark.parametrize("flags, message", [
    (["--total-timesteps", "0"], "total_timesteps: must be >= 1"),
    (["--n-envs", "0"], "n_envs: must be >= 1"),
    (["--n-envs", "-3"], "n_envs: must be >= 1"),
    (["--seed", "-1"], "seed: must be >= 0"),
    (["--threads", "0"], "threads: must be >= 1"),
    (["--device", "tpu"], "device: 'tpu' is not auto"),
    (["--profile", "quik"], "Did you mean 'quick'"),
    (["--algo", "ddpg"], "unknown algorithm 'ddpg'"),
    (["--hyper", "learning_rat=1e-4"], "no hyperparameter 'learning_rat'. Did you mean 'learning_rate'?"),
    (["--hyper", "n_epochs=0"], "n_epochs must be >= 1, got 0"),
    (["--hyper", "batch_size"], "--hyper takes KEY=VALUE, got 'batch_size'"),
    (["--algo", "sac", "--hyper", "seq_len=-2"], "seq_len"),
])
def test_bad_command_line_numbers_get_one_line_and_write_nothing(tmp_path, capsys, flags, message):
    from vinepaper.experiments.cli import main

    argv = ["train", "--algo", "ppo", "--profile", "smoke", "--runs-dir", str(tmp_path), *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_papermill_style_string_parameters_are_named_before_anything_is_written(tmp_path):
    from vinepaper.config import ConfigError

    with pytest.raises(ConfigError, match=r"TrainArgs.seed: expected an integer, got 'abc'"):
        TrainArgs(algo="ppo", seed="abc", runs_dir=str(tmp_path))
    with pytest.raises(ConfigError, match=r"TrainArgs.resume: expected true or false, got 1"):
        TrainArgs(resume=1)
    with pytest.raises(ConfigError, match=r"TrainArgs.n_envs: expected an integer or null"):
        train(_args(tmp_path, "ppo"), n_envs=2.5)
    assert list(tmp_path.iterdir()) == []


class _Crash(Exception):
    """Stands in for a kill: raised right after a checkpoint, nothing cleaned up."""


def _weights(path):
    from vinepaper.agents import savefile

    tree, _ = savefile.load(path)
    flat = {}

    def walk(node, name):
        if hasattr(node, "shape") and hasattr(node, "dtype"):
            flat[name] = node
        elif isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{name}/{k}")
        elif isinstance(node, list | tuple):
            for k, v in enumerate(node):
                walk(v, f"{name}/{k}")

    walk(tree, "")
    return flat


@pytest.mark.slow
@pytest.mark.parametrize("algo, steps", [("ppo", 3072), ("sac", 1800), ("sac_residual", 1800)])
def test_killed_and_resumed_is_the_uninterrupted_run_bit_for_bit(tmp_path, monkeypatch, algo, steps):
    import torch

    from vinepaper.experiments import training

    whole = train(_args(tmp_path / "whole", algo, total_timesteps=steps))
    calls = []

    def crash(run, state):
        calls.append(state["timesteps"])
        raise _Crash

    monkeypatch.setattr(training, "_after_checkpoint", crash)
    with pytest.raises(_Crash):
        train(_args(tmp_path / "cut", algo, total_timesteps=steps))
    monkeypatch.undo()
    cut = tmp_path / "cut" / "smoke" / f"{algo}-seed0"
    assert calls and 0 < calls[0] < steps and not (cut / "summary.json").exists()
    with open(cut / "episodes.csv", "a", newline="") as fh:  # what a killed run logged after its checkpoint
        csv.writer(fh).writerow([10**6, 10**6, 0, -1, 1, 0, "collision"])
    resumed = train(_args(tmp_path / "cut", algo, total_timesteps=steps))
    assert _rows(resumed / "episodes.csv") == _rows(whole / "episodes.csv")
    assert _rows(resumed / "eval.csv") == _rows(whole / "eval.csv")
    a, b = _weights(whole / "model.safetensors"), _weights(resumed / "model.safetensors")
    assert a.keys() == b.keys() and len(a) > 10
    assert all(torch.equal(torch.as_tensor(a[k]), torch.as_tensor(b[k])) for k in a), \
        [k for k in a if not torch.equal(torch.as_tensor(a[k]), torch.as_tensor(b[k]))][:5]


@pytest.mark.slow
def test_a_finished_run_reruns_as_a_no_op_and_rewrites_a_missing_policy(tmp_path):
    run = train(_args(tmp_path, "sac", total_timesteps=700))
    before = {p.name: p.stat().st_mtime_ns for p in run.iterdir() if p.is_file()}
    (run / POLICY_FILE).unlink()
    assert train(_args(tmp_path, "sac", total_timesteps=700)) == run
    assert (run / POLICY_FILE).exists()
    after = {p.name: p.stat().st_mtime_ns for p in run.iterdir() if p.is_file()}
    assert {k: v for k, v in after.items() if k != POLICY_FILE.split("/")[-1]} == \
        {k: v for k, v in before.items() if k != POLICY_FILE}


@pytest.mark.slow
def test_a_run_killed_after_its_final_checkpoint_completes(tmp_path):
    run = train(_args(tmp_path, "ppo", total_timesteps=1024))
    episodes = _rows(run / "episodes.csv")
    for name in ("summary.json", "model.safetensors", POLICY_FILE):
        (run / name).unlink()
    assert train(_args(tmp_path, "ppo", total_timesteps=1024)) == run
    assert (run / POLICY_FILE).exists() and (run / "summary.json").exists()
    assert _rows(run / "episodes.csv") == episodes


@pytest.mark.slow
def test_a_checkpoint_with_a_missing_file_is_refused_and_nothing_deleted(tmp_path):
    from vinepaper.experiments import training

    class Stop(Exception):
        pass

    def stop(run, state):
        raise Stop

    import pytest as _pytest

    mp = _pytest.MonkeyPatch()
    mp.setattr(training, "_after_checkpoint", stop)
    with pytest.raises(Stop):
        train(_args(tmp_path, "sac", total_timesteps=1600))
    mp.undo()
    run = tmp_path / "smoke" / "sac-seed0"
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    (run / "checkpoints" / state["checkpoint"] / "model.safetensors").unlink()
    rows = _rows(run / "episodes.csv")
    with pytest.raises(RuntimeError, match=r"model.safetensors is missing: restore the file"):
        train(_args(tmp_path, "sac", total_timesteps=1600))
    assert _rows(run / "episodes.csv") == rows  # the logs were not deleted


@pytest.mark.slow
def test_ctrl_c_saves_a_checkpoint_and_the_printed_command_resumes_the_same_run_hyper_included(tmp_path):
    """A run with ``--hyper`` is interrupted by Ctrl-C and resumed by the very command it prints: the resumed run
    keeps the overrides and writes the episode log of a run never interrupted."""
    import re
    import shlex
    import signal
    import subprocess
    import sys
    import time

    steps = 4000
    whole = train(_args(tmp_path / "whole", "sac", total_timesteps=steps, hyper={"gamma": 0.98}))
    cmd = [sys.executable, "-m", "vinepaper.experiments.cli", "train", "--algo", "sac", "--profile", "smoke",
           "--map", "synthetic", "--runs-dir", str(tmp_path / "cut"), "--no-progress-bar",
           "--total-timesteps", str(steps), "--hyper", "gamma=0.98"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = tmp_path / "cut" / "smoke" / "sac-seed0"
    t0 = time.perf_counter()
    while not ((run / "episodes.csv").exists() and len(_rows(run / "episodes.csv")) > 3):
        assert p.poll() is None and time.perf_counter() - t0 < 120
        time.sleep(0.1)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    printed = re.search(r"resume with: (vinepaper train .*)$", err, re.M | re.I)
    assert printed, err[-2000:]
    argv = shlex.split(printed.group(1))
    assert "--hyper" in argv and "gamma=0.98" in argv and "--no-progress-bar" in argv
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    assert 0 < state["timesteps"] < steps and not (run / "summary.json").exists()
    done = subprocess.run([sys.executable, "-m", "vinepaper.experiments.cli", *argv[1:]],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((run / "config.json").read_text())["hyper"]["gamma"] == 0.98
    assert _rows(run / "episodes.csv") == _rows(whole / "episodes.csv")


@pytest.mark.slow
def test_a_checkpoint_inside_the_tracker_warm_up_resumes_exactly(tmp_path):
    """The labelled TD3 variant's demonstrations are part of the run's state too."""
    import numpy as np
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from vinepaper.agents import make_agent, savefile
    from vinepaper.agents.demos import TrackerWarmup
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.experiments import checkpoint as ckpt

    hyper = {"batch_size": 8, "buffer_size": 20000, "learning_starts": 800, "warmup": "tracker"}

    def fresh():
        env = VecMonitor(VineyardVecEnv(4, "synthetic", seed=0))
        m = make_agent("td3", env, hyper, seed=0, device="cpu")
        m.warmup_policy = TrackerWarmup()
        return m, env

    m, env = fresh()
    m.learn(400)  # inside the warm-up
    name = ckpt.write(tmp_path, m, env, hyper)
    m.learn(800)
    m2, env2 = fresh()
    m2 = ckpt.load_agent("td3", tmp_path / name / ckpt.MODEL, env=env2, device="cpu")
    m2.warmup_policy = TrackerWarmup()
    ckpt.load_buffer(m2, tmp_path / name / ckpt.BUFFER)
    ckpt.restore(m2, env2, savefile.load(tmp_path / name / ckpt.RUNTIME)[0])
    m2.learn(800)
    assert m2.num_timesteps == m.num_timesteps == 1200
    assert all(torch.equal(p, q) for p, q in zip(m.actor.parameters(), m2.actor.parameters(), strict=True))
    np.testing.assert_array_equal(m.buffer.actions, m2.buffer.actions)


@pytest.mark.slow
def test_no_resume_keeps_the_previous_run_and_reruns_refuse_what_they_cannot_continue(tmp_path):
    run = train(_args(tmp_path, "ppo", total_timesteps=1024))
    rows = _rows(run / "episodes.csv")
    with pytest.raises(RuntimeError, match=r"at 1,024 timesteps, beyond the budget of 512"):
        train(_args(tmp_path, "ppo", total_timesteps=512))
    state_file = run / "checkpoints" / "state.json"
    good = state_file.read_text()
    state_file.write_text("{garbage")
    with pytest.raises(RuntimeError, match="state.json is unreadable"):
        train(_args(tmp_path, "ppo", total_timesteps=2048))
    state_file.write_text(json.dumps({**json.loads(good), "episodes": 10**9}))
    with pytest.raises(RuntimeError, match=r"has \d+ episodes but the checkpoint .* saw 1000000000"):
        train(_args(tmp_path, "ppo", total_timesteps=2048))
    state_file.write_text(good)
    (run / "episodes.csv").rename(tmp_path / "moved.csv")
    with pytest.raises(RuntimeError, match="resuming would leave a gap"):
        train(_args(tmp_path, "ppo", total_timesteps=2048))
    (tmp_path / "moved.csv").rename(run / "episodes.csv")
    again = train(_args(tmp_path, "ppo", total_timesteps=1024, resume=False))
    kept = [p for p in run.parent.iterdir() if p.name.startswith("ppo-seed0.previous-")]
    assert again == run and len(kept) == 1 and _rows(kept[0] / "episodes.csv") == rows
    with pytest.raises(TypeError, match="train\\(\\) takes a TrainArgs"):
        train("smoke")
    from vinepaper.config import ConfigError

    with pytest.raises(ConfigError, match="cuda:x"):
        TrainArgs(device="cuda:x")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match="is a file, not a directory"):
        TrainArgs(runs_dir=str(tmp_path / "afile"))


def test_train_help_lists_every_flag_with_its_help_and_default(capsys):
    from vinepaper.experiments.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    for name in TrainArgs().__dict__:
        flag = "--map" if name == "map_source" else "--" + name.replace("_", "-")
        assert flag in out, flag
    flat = " ".join(out.split())  # argparse wraps the help to the terminal's width, mid-phrase
    assert "fixes the whole run" in flat and "(default: quick)" in flat and "td3_bc" in flat
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.startswith("vinepaper ")


@pytest.mark.slow
def test_hyper_overrides_reach_the_agent_and_a_resume_keeps_them(tmp_path, capsys):
    """``--hyper`` goes over the profile's hyperparameters into the agent and config.json; resuming with other
    values is refused with the fix, not silently mixed."""
    import json

    from vinepaper.config import ConfigError
    from vinepaper.experiments.cli import main

    argv = ["train", "--algo", "ppo", "--profile", "smoke", "--map", "synthetic", "--runs-dir", str(tmp_path),
            "--no-progress-bar", "--hyper", "n_epochs=1", "--hyper", "learning_rate=1e-4", "--total-timesteps", "512"]
    assert main(argv) == 0
    run = tmp_path / "smoke" / "ppo-seed0"
    config = json.loads((run / "config.json").read_text())
    assert config["hyper"]["n_epochs"] == 1 and config["hyper"]["learning_rate"] == 1e-4
    assert config["hyper"]["horizon"] == 256  # the profile's own stay
    from vinepaper.agents.agentfile import load_agent

    model = load_agent("ppo", run / "model.safetensors")
    assert model.n_epochs == 1 and model.learning_rate == 1e-4
    (run / "summary.json").unlink()  # make it a run to continue
    with pytest.raises(ConfigError, match="was started with hyperparameters"):
        train(TrainArgs(algo="ppo", profile="smoke", map_source="synthetic", runs_dir=str(tmp_path),
                        progress_bar=False, hyper={"n_epochs": 2}, total_timesteps=1024))


def test_a_budget_can_name_its_own_seeds():
    """quick: ten seeds for the profile, three for the paper-faithful TD3 (issue 13); a bad list is named."""
    from vinepaper.config import ConfigError, from_dict
    from vinepaper.profiles import Budget, load_profile

    prof = load_profile("quick")
    assert prof.seeds_for("ppo") == list(range(10)) and prof.seeds_for("td3") == [0, 1, 2]
    assert set(prof.seeds_for("td3_bc")) <= set(prof.seeds)
    for bad in ([], [-1], ["0"]):
        with pytest.raises(ConfigError, match="seeds must be a non-empty list"):
            from_dict(Budget, {"total_timesteps": 10, "seeds": bad})


def test_the_printed_resume_command_gives_back_the_same_run_flags_and_hyperparameters_included(monkeypatch, tmp_path):
    import shlex

    from vinepaper.experiments import cli, training

    args = TrainArgs(algo="sac", seed=3, profile="smoke", map_source="synthetic", n_envs=2, runs_dir=str(tmp_path),
                     threads=1, total_timesteps=500, device="cpu", progress_bar=False,
                     hyper={"learning_rate": 1e-4, "seq_len": 8, "noise_type": "ou"})
    cmd = training.resume_command(args)
    assert "--hyper learning_rate=0.0001" in cmd and "noise_type=\"ou\"" in cmd and "--no-progress-bar" in cmd
    seen = []
    monkeypatch.setattr(training, "train", lambda a: seen.append(a) or tmp_path)
    argv = shlex.split(cmd)
    assert argv[:2] == ["vinepaper", "train"]
    assert cli.main(argv[1:]) == 0
    got = seen[0]
    named = {"algo", "seed", "profile", "map_source", "resume"}  # the run's name and map; resume: it resumes
    changed = {f.name for f in dataclasses.fields(TrainArgs) if getattr(args, f.name) != f.default}
    assert changed - named == {f.name for f in dataclasses.fields(TrainArgs)} - named  # a new field: set it above
    for field in (f.name for f in dataclasses.fields(TrainArgs)):
        assert getattr(got, field) == getattr(args, field), field
    # a run started afresh (--no-resume) is continued by its resume command; defaults are left out
    fresh = TrainArgs(algo="ppo", seed=0, profile="smoke", map_source="synthetic", resume=False)
    assert training.resume_command(fresh) == "vinepaper train --algo ppo --seed 0 --profile smoke --map synthetic"
