"""Benchmarks are not gates; this runs each at a tiny size so it keeps working."""

import importlib.util

from vinepaper import paths


def _load(name):
    spec = importlib.util.spec_from_file_location(name, paths.ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_env_runs_tiny(capsys):
    _load("bench_env").main(["--seconds", "0.02", "--sizes", "1", "4", "--map", "synthetic"])
    out = capsys.readouterr().out
    assert "reference: per-robot Python loop" in out and "VineyardVecEnv, 4 robots" in out


def test_bench_planners_runs_tiny(capsys):
    _load("bench_planners").main(["--tiny"])
    out = capsys.readouterr().out
    assert "weighted A*" in out and "CHOMP" in out and "STOMP" in out


def test_bench_training_runs_tiny(capsys):
    _load("bench_training").main(["--seconds", "0.1", "--algos", "ppo", "sac", "--n-envs", "4",
                                  "--learning-starts", "100", "--repeats", "10"])
    out = capsys.readouterr().out
    assert "ppo" in out and "sac" in out and "GFLOP" in out
