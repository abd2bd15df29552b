"""Benchmarks are not gates; this runs each at a tiny size so it keeps working."""

import importlib.util
import json
import re

import pytest

from vinepaper import paths

NUMBER = re.compile(r"-?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?")


def _rows(out: str, label: str) -> list[list[float]]:
    """The numbers after ``label`` on every output line that starts with it (thousands separators dropped)."""
    return [[float(x.replace(",", "")) for x in NUMBER.findall(line[len(label):])]
            for line in out.splitlines() if line.startswith(label)]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, paths.ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _record(path) -> tuple[str, list[dict]]:
    """A measurement record's stamp line and its CSV rows."""
    import csv

    stamp = path.with_suffix(".md").read_text().split("\n", 1)[0]
    with open(path.with_suffix(".csv")) as fh:
        return stamp, list(csv.DictReader(fh))


def test_a_measurement_record_is_its_figures_with_what_measured_them(tmp_path):
    from vinepaper import measurements
    from vinepaper.analysis import prose

    rows = [{"what": "a", "rate": 1234.5678, "x": 12.0}, {"what": "b", "rate": 2.0, "x": 1.5, "extra": 7}]
    cols = [("what", "what", measurements.text), ("rate", "rate", measurements.fixed(1)),
            ("x", "speed-up", measurements.times), ("extra", "extra", measurements.text)]
    stamp = measurements.stamp("benchmarks/bench_x.py", 1, load=0.5)
    assert stamp.startswith("Measured by benchmarks/bench_x.py on ") and ", 1 thread(s), load average 0.5" in stamp
    assert re.search(r"commit [0-9a-f]{7}|commit unknown", stamp)
    md = measurements.write(tmp_path, "x", rows, cols, stamp, note="Targets: none.")
    assert md.read_text().splitlines()[2:6] == ["| what | rate | speed-up | extra |", "|---|---|---|---|",
                                                "| a | 1,234.6 | 12x |  |", "| b | 2.0 | 1.50x | 7 |"]
    assert _record(md)[1][1] == {"what": "b", "rate": "2.0", "x": "1.5", "extra": "7"}  # every key, unrounded
    assert _record(md)[1][0]["rate"] == "1234.5678"
    body = prose.render(md)  # a document quotes it: the table, the note, then the stamp in italics
    assert body.startswith("| what |") and body.rstrip().endswith(f"*{stamp}*") and "Targets: none." in body
    with pytest.raises(ValueError, match="no measurements to write for 'y'"):
        measurements.write(tmp_path, "y", [], cols, stamp)


def test_bench_env_runs_tiny(capsys, tmp_path):
    _load("bench_env").main(["--seconds", "0.02", "--sizes", "1", "4", "--map", "synthetic", "--write", str(tmp_path)])
    out = capsys.readouterr().out
    stamp, rec = _record(tmp_path / "env_throughput.md")
    assert "bench_env.py" in stamp and len(rec) == 6
    assert [float(r["vs_reference"]) for r in rec][0] == 1.0
    for r in rec:  # the record holds what was printed
        assert float(r["robot_steps_per_s"]) == pytest.approx(_rows(out, r["what"])[0][0], abs=0.51)
    ref = _rows(out, "reference: per-robot Python loop")
    vec = _rows(out, "VineyardVecEnv, 4 robots (with auto-resets)")
    assert len(ref) == 1 and len(vec) == 1
    rate_ref, rate_vec, ratio = ref[0][0], vec[0][0], vec[0][-1]
    assert rate_ref > 0 and rate_vec > 0  # robot-steps/s
    assert abs(ratio - rate_vec / rate_ref) <= 0.051 * ratio + 0.06  # the "x reference" column is rate / reference


def test_bench_planners_runs_tiny(capsys, tmp_path):
    _load("bench_planners").main(["--tiny", "--write", str(tmp_path)])
    out = capsys.readouterr().out
    stamp, rec = _record(tmp_path / "planner_speed.md")
    assert "bench_planners.py" in stamp and [r["what"].split(",")[0] for r in rec] == ["weighted A*", "CHOMP", "STOMP"]
    assert all(float(r["speed_up"]) == pytest.approx(float(r["reference_s"]) / float(r["vinepaper_s"])) for r in rec)
    rows = [line for line in out.splitlines() if line.rstrip().endswith("x")]
    assert [r.split(",")[0].split(" (")[0] for r in rows][-2:] == ["CHOMP", "STOMP"]
    assert any(r.startswith("weighted A*") for r in rows)
    for r in rows:  # vinepaper [s], reference [s], speed-up = reference / vinepaper
        fast, ref, speedup = (float(x) for x in r[72:].replace("x", "").split())
        assert fast > 0 and ref > 0, r
        # the columns are printed rounded (4, 2 and 0 decimals): the speed-up lies within what they allow
        lo, hi = max(ref - 0.005, 0.0) / (fast + 5e-5), (ref + 0.005) / max(fast - 5e-5, 1e-12)
        assert lo - 0.5 <= speedup <= hi + 0.5, r


def test_bench_paper_cost_runs_tiny_and_its_projection_is_its_figures(capsys, tmp_path):
    out = _load("bench_paper_cost").main(["--updates", "1", "--steps", "2", "--batch", "8", "--precisions", "fp32",
                                          "--write", str(tmp_path)])
    assert [r["algo"] for r in out["rows"]] == ["sac", "td3"]
    for r in out["rows"]:
        assert r["updates_per_s"] > 0 and r["vector_step_ms"] > 0 and r["mean_episode_steps"] > 0
        vec = r["episodes"] * r["mean_episode_steps"] / 16
        assert r["projected_s"] == pytest.approx(vec * (1 / r["updates_per_s"] + r["vector_step_ms"] / 1e3))
        assert r["projected_s_at_step_limit"] >= r["projected_s"]
    assert "projected wall time per seed" in (tmp_path / "paper_cost.md").read_text()
    assert "TD3 | fp32 | cpu" in capsys.readouterr().out


@pytest.mark.slow
def test_bench_training_runs_tiny(capsys, tmp_path):
    _load("bench_training").main(["--seconds", "0.1", "--algos", "ppo", "sac", "--n-envs", "4",
                                  "--learning-starts", "100", "--repeats", "10", "--write", str(tmp_path)])
    out = capsys.readouterr().out
    stamp, rec = _record(tmp_path / "training_throughput.md")
    assert [r["algo"] for r in rec] == ["ppo", "sac"] and "| SAC |" in (tmp_path / "training_throughput.md").read_text()
    for algo in ("ppo", "sac"):
        (row,) = _rows(out, f"{algo} ")
        env_steps, grad_steps, gflop, achieved, allowed, infer1, infer64 = row
        assert env_steps > 0 and grad_steps > 0 and gflop > 0 and allowed > 0 and infer1 > 0 and infer64 > 0
        assert achieved == pytest.approx(grad_steps * gflop, rel=0.02, abs=0.02)


def test_bench_recurrent_ppo_runs_tiny_and_both_passes_learn_the_same(capsys, tmp_path):
    _load("bench_recurrent_ppo").main(["--updates", "1", "--n-envs", "2", "--horizon", "64", "--rounds", "2",
                                       "--write", str(tmp_path)])
    out = capsys.readouterr().out
    stamp, rec = _record(tmp_path / "recurrent_ppo_speed.md")
    assert "bench_recurrent_ppo.py" in stamp and "best of 2" in stamp and len(rec) == 2
    assert float(rec[0]["vs_reference"]) == 1.0 and float(rec[1]["env_steps_per_s"]) > 0
    apart = float(re.search(r"differ by at most (\S+)\.$", out.strip()).group(1))
    assert apart < 1e-4  # the same updates, to rounding


@pytest.mark.slow
def test_bench_training_side_by_side_runs_tiny(capsys):
    """Four timings in child processes (1 thread / the defaults, alone / two at once), each printed."""
    _load("bench_training").main(["--side-by-side", "--seconds", "0.1", "--algos", "sac", "--n-envs", "2",
                                  "--learning-starts", "60"])  # a short warm-up: PPO's is a whole rollout
    out = capsys.readouterr().out
    rows = [[float(x.replace(",", "")) for x in NUMBER.findall(line)] for line in out.splitlines()
            if re.match(r"^\s+\d+\s+[12]\s", line)]
    # each rate is printed rounded to whole steps/s: at this tiny size on a loaded machine one may print 0
    assert len(rows) == 4 and all(r[2] >= 0 and r[3] >= r[2] for r in rows) and rows[0][2] > 0, out
    assert [r[1] for r in rows] == [1, 2, 1, 2] and "two runs at once" in out


@pytest.mark.slow
def test_bench_training_precision_runs_tiny(capsys, tmp_path):
    _load("bench_training").main(["--precision", "--seconds", "0.1", "--algos", "sac", "--n-envs", "4",
                                  "--learning-starts", "100", "--write", str(tmp_path)])
    (rec,) = _record(tmp_path / "training_precision.md")[1]
    assert float(rec["speed_up"]) == pytest.approx(float(rec["bf16"]) / float(rec["fp32"]))
    (row,) = _rows(capsys.readouterr().out, "sac ")
    fp32, bf16, ratio = row
    # the printed rates are rounded to whole steps/s (tiny at this size), the ratio is not: allow their rounding
    assert fp32 > 0 and bf16 > 0 and ratio == pytest.approx(bf16 / fp32, abs=0.01 + 0.5 * (1 / fp32 + 1 / bf16) * ratio)


@pytest.mark.parametrize("bf16", [True, False], ids=["bf16-native", "bf16-absent"])
def test_bench_training_kernels_times_each_lstm_and_the_grouped_twins(capsys, tmp_path, monkeypatch, bf16):
    """``--kernels``: every LSTM shape of the four recurrent networks, counted as the networks hold them, fp32 and
    (where the CPU runs it natively) bf16, and the critics' twins as one grouped call; the printed summary is the
    JSON's count-weighted ratio. Both branches run on every CPU: the bf16 one with a stand-in for the bf16 LSTM
    where the CPU has none, the other forced."""
    mod = _load("bench_training")
    native, _ = mod.bf16_lstm_support()
    if bf16 and not native:  # time the bf16 column with fp32 LSTMs: the branch's printing and arithmetic are tested
        real = mod._lstm_seconds
        monkeypatch.setattr(mod, "_lstm_seconds", lambda i, h, b, n, p, r: real(i, h, b, n, "fp32", r))
        monkeypatch.setattr(mod, "matmul_gflops", lambda dtype=None, **kw: 1.0)
    monkeypatch.setattr(mod, "bf16_lstm_support", lambda: (True, "forced") if bf16 else (False, "no bf16 here"))
    out_json = tmp_path / "k.json"
    mod.main(["--kernels", "--batch", "2", "--seq-len", "3", "--kernel-repeats", "2", "--json", str(out_json),
              "--write", str(tmp_path)])
    out = capsys.readouterr().out
    data = json.loads(out_json.read_text())
    rows = data["lstm_kernels"]
    precs = ("fp32", "bf16") if bf16 else ("fp32",)
    record = _record(tmp_path / "training_kernels.md")[1]
    assert len(record) == len(rows)
    for r, rec in zip(rows, record, strict=True):  # the record's ratio: grouped against twice the separate time
        for p in precs:
            if p + "_grouped_us" in r:
                assert float(rec[p + "_grouped_ratio"]) == pytest.approx(r[p + "_grouped_us"] / (2 * r[p + "_us"]))
    assert data["precisions"] == list(precs)
    assert out.splitlines()[0].startswith("CPU: ") and data["cpu"]["isa"] in out.splitlines()[0]
    assert f"precisions timed: {', '.join(precs)}" in out
    held = {(r["network"], r["lstm"]): r["count"] for r in rows}
    assert held == {("SAC actor", "256->128"): 1, ("SAC critic", "256->128"): 1, ("TD3 actor", "128->128"): 1,
                    ("TD3 critic", "128->128"): 2, ("TD3 critic", "64->64"): 3, ("TD3 critic", "64->32"): 1}
    for r in rows:
        i, h = map(int, r["lstm"].split("->"))
        for p in precs:
            assert r[f"{p}_us"] > 0
            assert r[f"{p}_gflops"] == pytest.approx(3 * 2 * 4 * h * (i + h) * 2 * 3 / (r[f"{p}_us"] * 1e3), rel=1e-9)
        assert ("bf16_us" in r) == bf16
        assert ("fp32_grouped_us" in r) == r["network"].endswith("critic")
    assert "1 thread(s)" in out  # --threads (default 1), as one campaign run
    for name in ("SAC critic", "TD3 critic"):
        mine = [r for r in rows if r["network"] == name]
        printed = [line.split() for line in out.splitlines() if line.startswith(name + " ")]
        assert len(printed) == len(mine)
        for r, cells in zip(mine, printed, strict=True):  # each row's two ratio columns: grouped / (2 x separate)
            want = [r[f"{p}_grouped_us"] / (2 * r[f"{p}_us"]) for p in precs]
            got = [float(c) for c in cells[-2:] if c != "-"]
            assert got == pytest.approx(want, abs=0.006)
            assert (cells[-1] == "-") == (not bf16)
        (line,) = [x for x in out.splitlines() if x.startswith(name + "s grouped")]
        for p in precs:
            grouped = sum(r["count"] * r[f"{p}_grouped_us"] for r in mine)
            want = grouped / sum(2 * r["count"] * r[f"{p}_us"] for r in mine)
            assert float(re.search(rf"([\d.]+)x \({p}\)", line).group(1)) == pytest.approx(want, abs=0.006), line
        assert ("(bf16)" in line) == bf16


@pytest.mark.slow
def test_bench_training_before_after_times_an_older_commit(capsys):
    """``--before REV`` times REV's code (exported with git) and this tree's, alternately, in child processes."""
    _load("bench_training").main(["--before", "HEAD", "--seconds", "0.1", "--algos", "sac", "--n-envs", "2",
                                  "--learning-starts", "60", "--before-repeats", "1"])
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if line.startswith("sac ")]
    assert len(lines) == 3 and "HEAD fp32" in lines[0] and "now fp32" in lines[1] and "now bf16" in lines[2], out
    assert lines[0].split()[4] == "1.00x", out
    assert all(float(line.split()[3].replace(",", "")) > 0 for line in lines), out
    with pytest.raises(SystemExit, match="cannot read that commit"):
        _load("bench_training").main(["--before", "no-such-commit", "--seconds", "0.1", "--algos", "sac"])


def test_bench_legs_runs_tiny(capsys, tmp_path):
    _load("bench_legs").main(["--tiny", "--write", str(tmp_path)])
    out = capsys.readouterr().out
    (rec,) = _record(tmp_path / "leg_protocol_speed.md")[1]
    ratio = float(rec["batched_legs_per_s"]) / float(rec["reference_legs_per_s"])
    assert float(rec["speed_up"]) == pytest.approx(ratio)
    rows = _rows(out, "scripted heading controller")
    assert len(rows) == 1
    ref, batched, steps, speedup = rows[0]
    assert ref > 0 and batched > 0 and steps > 0
    assert abs(speedup - batched / ref) <= 0.06 * speedup + 0.1  # the ratio column is batched / reference


@pytest.mark.slow
def test_bench_pipeline_plans_a_fresh_clone(capsys):
    _load("bench_pipeline").main(["--profile", "smoke", "--map", "synthetic", "--dry-run"])
    out = capsys.readouterr().out
    assert "fresh clone of" in out and "rc 0" in out
    assert "steps: {" in out and "'train': 4" in out  # the smoke profile has no committed runs: it trains


def test_bench_stats_runs_tiny(capsys):
    _load("bench_stats").main(["--reps", "50", "--agents", "3"])
    out = capsys.readouterr().out
    assert "6 ordered pairs" in out and "speed-up:" in out


def test_bench_controllers_runs_tiny(capsys):
    rows = _load("bench_controllers").main(["--tiny", "--map", "synthetic"])
    names = [r["controller"] for r in rows]
    assert names[:3] == ["tracker", "MPPI", "residual"]  # the committed residual agent, and its fallback switch
    assert len(names) == 3 or names[3].startswith("res.+fallback")
    assert all(r["ms_per_step"] > 0 and r["steps"] > 0 for r in rows)
    out = capsys.readouterr().out
    (ref,) = _rows(out, "MPPI rollouts one sample at a time (reference):")
    assert ref[0] > 0 and ref[-1] == pytest.approx(ref[0] / rows[1]["ms_per_step"], rel=0.1, abs=1)


def test_bench_pipeline_records_one_row_per_profile_and_map(tmp_path):
    """``--record``: the regeneration table the README quotes keeps the latest measurement of each profile."""
    import pandas as pd

    record = _load("bench_pipeline").record
    record("quick", "aerial", 165.4, {"robot_model": 1, "results": 1}, [10.0, 20.0], "", "abc1234", tmp_path)
    record("smoke", "synthetic", 400.0, {"train": 4, "evaluate": 4}, [1.0] * 9, "", "abc1234", tmp_path)
    md = record("quick", "aerial", 129.0, {"results": 1}, [5.0], " M figures/x.md\n", "def5678", tmp_path)
    df = pd.read_csv(tmp_path / "timings" / "regeneration.csv")
    assert list(df["profile"]) == ["quick", "smoke"] and list(df["wall s"]) == [129, 400]
    assert list(df["trainings, evaluations, benchmarks"]) == [0, 8] and list(df["files changed"]) == [1, 0]
    text = md.read_text()
    assert "bench_pipeline.py --record" in text and "| quick" in text and "def5678" in text
