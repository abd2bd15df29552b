"""Training throughput per algorithm at the quick profile's settings, beside a FLOP estimate of what the
networks allow on this machine, and policy inference cost per control step (batch 1 and 64).

    python benchmarks/bench_training.py                 # ~20 s of training per algorithm
    python benchmarks/bench_training.py --seconds 2 --algos ppo sac   # tiny (CI)
    python benchmarks/bench_training.py --profile paper --algos td3  # the paper's batch of 2048 sequences
    python benchmarks/bench_training.py --side-by-side --algos td3   # one run alone vs two at once, by threads
    python benchmarks/bench_training.py --precision --algos sac td3  # fp32 against bf16 updates, same run
    python benchmarks/bench_training.py --before 45ec488 --algos sac td3  # this tree against an older commit's
    python benchmarks/bench_training.py --kernels       # each LSTM of the recurrent agents alone; twin critics grouped

``--write figures/timings`` (with any of these but ``--before``) also writes the figures as a measurement record
(``training_throughput``, ``training_side_by_side``, ``training_precision``, ``training_kernels`` .csv / .md) that the
documents quote.

"What the networks allow": the FLOPs one gradient step needs (forward + backward ~ 3x a forward pass of every
network it touches, 2 FLOPs per weight per sample-step) divided by this machine's measured dense matmul rate.
Prints a table; not a pass/fail gate.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tarfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch


def matmul_gflops(n: int = 1024, repeats: int = 10, device: str = "cpu", dtype=torch.float32) -> float:
    a = torch.randn(n, n, device=device, dtype=dtype)
    b = torch.randn(n, n, device=device, dtype=dtype)
    a @ b
    t0 = time.perf_counter()
    for _ in range(repeats):
        a @ b
    if device == "cuda":
        torch.cuda.synchronize()
    return 2 * n**3 * repeats / (time.perf_counter() - t0) / 1e9


def flops_per_update(algo: str, hyper: dict) -> float:
    """Forward+backward FLOPs of one gradient step (x3 a forward pass; 2 FLOPs per weight per sample-step)."""
    from vinepaper.agents import parameter_count

    p = parameter_count(algo)
    if algo in ("sac", "td3"):
        tokens = hyper.get("batch_size", 2048) * (hyper.get("seq_len", 10) + 1)
        passes = 2.0  # current and target networks, roughly
    elif algo in ("sac_ff", "td3_ff"):
        tokens, passes = hyper.get("batch_size", 256), 2.0
    else:  # PPO: one minibatch
        tokens, passes = hyper.get("batch_size", 512), 1.0
    return 3 * 2 * p * tokens * passes


def bench_algo(algo: str, seconds: float, n_envs: int, device: str, learning_starts: int = 2000,
               profile: str = "quick", precision: str | None = None) -> dict:
    from vinepaper.agents import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.profiles import load_profile
    from vinepaper.sim.env import make_task

    hyper = dict(load_profile(profile).budget(algo).hyper)
    hyper.pop("buffer_size", None)
    if algo in ("sac", "td3", "sac_ff", "td3_ff"):
        hyper.update(buffer_size=200_000, learning_starts=learning_starts)
    if precision is not None:
        hyper["precision"] = precision
    env = VineyardVecEnv(n_envs, make_task("auto"), seed=0)
    model = make_agent(algo, env, hyper, seed=0, device=device)
    model.learn(2048 if algo in ("ppo", "recurrent_ppo") else learning_starts + 16 * n_envs,  # warm-up
                reset_num_timesteps=False)
    t0, s0 = time.perf_counter(), model.num_timesteps
    u0 = model._n_updates
    chunk = 3000 if algo in ("ppo", "recurrent_ppo") else 16 * n_envs
    while time.perf_counter() - t0 < seconds:
        model.learn(chunk, reset_num_timesteps=False)
    el = time.perf_counter() - t0
    steps = model.num_timesteps - s0
    updates = model._n_updates - u0
    if algo in ("ppo", "recurrent_ppo"):  # SB3 counts epochs x minibatches in _n_updates as epochs only
        n_batches = max(1, (model.n_steps * n_envs) // model.batch_size)
        updates *= n_batches
        hyper.setdefault("batch_size", model.batch_size)
    return {"algo": algo, "env_steps_per_s": steps / el, "grad_steps_per_s": updates / el,
            "flops_per_update": flops_per_update(algo, hyper)}


def inference_us(algo: str, batch: int, device: str, repeats: int = 300) -> float:
    from vinepaper.agents import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(batch, "synthetic", seed=0)
    model = make_agent(algo, env, {"buffer_size": 1000} if algo in ("sac", "td3", "sac_ff", "td3_ff") else {},
                       seed=0, device=device)
    obs = env.reset()
    state, start = None, np.ones(batch, bool)
    for _ in range(20):
        _, state = model.predict(obs, state, start, deterministic=True)
    t0 = time.perf_counter()
    for _ in range(repeats):
        _, state = model.predict(obs, state, np.zeros(batch, bool), deterministic=True)
    return (time.perf_counter() - t0) / repeats * 1e6


def _lstm_seconds(in_dim: int, hidden: int, batch: int, seq_len: int, precision: str, repeats: int) -> float:
    """[s] one forward + backward pass of a batch-first ``nn.LSTM(in_dim, hidden)`` over ``(batch, seq_len)`` on
    the CPU, as an update runs it (input and weights take gradients; bf16: under autocast)."""
    torch.manual_seed(0)
    lstm = torch.nn.LSTM(in_dim, hidden, batch_first=True)
    x = torch.randn(batch, seq_len, in_dim, requires_grad=True)

    def step():
        lstm.zero_grad(set_to_none=True)  # as an update: fresh gradients each time
        x.grad = None
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            y, _ = lstm(x)
        y.float().sum().backward()

    for _ in range(max(2, repeats // 10)):
        step()
    t0 = time.perf_counter()
    for _ in range(repeats):
        step()
    return (time.perf_counter() - t0) / repeats


def bf16_lstm_support() -> tuple[bool, str]:
    """Whether this CPU runs bfloat16 LSTMs natively (AVX-512 BF16 or AMX) and oneDNN builds them for it, tried once
    on a tiny LSTM; ``(False, why)`` otherwise (an AVX2-only CPU has no bf16 LSTM primitive in oneDNN, and where bf16
    is only emulated its timings would say nothing about bf16 hardware)."""
    from vinepaper.provenance import cpu

    isa = cpu()["isa"]
    if isa not in ("AMX", "AVX-512 BF16"):
        return False, f"this CPU ({isa}) has no native bfloat16 (AVX-512 BF16 or AMX): bf16 LSTMs are not timed"
    try:
        _lstm_seconds(8, 8, 2, 3, "bf16", 1)
    except RuntimeError as exc:
        return False, f"oneDNN builds no bf16 LSTM on this CPU ({isa}): {str(exc).splitlines()[0]}"
    return True, f"bf16 LSTMs run natively ({isa})"


def lstm_kernels(batch: int = 32, seq_len: int = 10, repeats: int = 100, precisions=("fp32", "bf16")) -> list[dict]:
    """Every LSTM of the recurrent agents' networks alone, forward + backward at the update's batch, in float32
    and in bfloat16 autocast, with its GFLOP/s (3x the forward's 2 FLOPs per weight per sample-step); for the
    critics also the twins as one grouped LSTM (block-diagonal weights: one call twice as wide, the layout that
    runs two critics in one network) against the two separate calls an update makes now."""
    from vinepaper.agents.networks import SACActor, SACCritic, TD3Actor, TD3Critic

    rows = []
    for name, net in (("SAC actor", SACActor()), ("SAC critic", SACCritic()), ("TD3 actor", TD3Actor()),
                      ("TD3 critic", TD3Critic())):
        shapes = Counter((m.input_size, m.hidden_size) for m in net.modules() if isinstance(m, torch.nn.LSTM))
        for (i, h), n in shapes.items():
            flops = 3 * 2 * 4 * h * (i + h) * batch * seq_len
            r = {"network": name, "lstm": f"{i}->{h}", "count": n}
            for prec in precisions:
                t = _lstm_seconds(i, h, batch, seq_len, prec, repeats)
                r[f"{prec}_us"], r[f"{prec}_gflops"] = t * 1e6, flops / t / 1e9
                if name.endswith("critic"):  # the twin critics' pair of this LSTM as one call twice as wide
                    r[f"{prec}_grouped_us"] = _lstm_seconds(2 * i, 2 * h, batch, seq_len, prec, repeats) * 1e6
            rows.append(r)
    return rows


def _worker(algo: str, seconds: float, n_envs: int, profile: str, learning_starts: int,
            precision: str | None = None) -> None:
    """One timing in this process (the side-by-side and before/after children): a JSON line on stdout."""
    import vinepaper

    r = bench_algo(algo, seconds, n_envs, "cpu", learning_starts, profile, precision)
    print("RESULT " + json.dumps({**r, "threads": torch.get_num_threads(), "library": vinepaper.__file__}), flush=True)


def side_by_side(algo: str, seconds: float, n_envs: int, profile: str, learning_starts: int) -> list[dict]:
    """Environment steps/s of one training alone and of two at once, with one thread each and with the
    defaults (every core each): what sharing the cores costs, measured in one go."""
    cores = os.cpu_count() or 1
    rows = []
    for threads in (1, None):
        for together in (1, 2):
            procs = [_child(algo, seconds, n_envs, profile, learning_starts, threads=threads) for _ in range(together)]
            rates = [r["env_steps_per_s"] for r in _results(procs)]
            rows.append({"threads": threads or cores, "runs": together, "env_steps_per_s_each": float(np.mean(rates)),
                         "env_steps_per_s_total": float(np.sum(rates))})
    return rows


def _child(algo: str, seconds: float, n_envs: int, profile: str, learning_starts: int, *, threads: int | None,
           pythonpath: str | None = None, precision: str | None = None) -> subprocess.Popen:
    """A worker process timing ``algo`` with ``threads`` threads (None: the defaults), importing vinepaper from
    ``pythonpath`` (None: this tree)."""
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env.pop(var, None)
        if threads is not None:
            env[var] = str(threads)
    if pythonpath is not None:  # in front of the caller's path
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, os.environ.get("PYTHONPATH")) if p)
    cmd = [sys.executable, __file__, "--worker", "--algos", algo, "--seconds", str(seconds), "--n-envs",
           str(n_envs), "--profile", profile, "--learning-starts", str(learning_starts)]
    if precision is not None:
        cmd += ["--worker-precision", precision]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)


def _results(procs, library: str | None = None) -> list[dict]:
    """Each worker's figures; ``library``: the folder every worker must have imported vinepaper from."""
    outs = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError("a timing worker failed (its error is above)")
    rows = [json.loads(line[7:]) for out in outs for line in out.splitlines() if line.startswith("RESULT ")]
    if len(rows) != len(procs):
        raise RuntimeError(f"{len(procs) - len(rows)} timing worker(s) printed no result")
    for r in rows:
        if library is not None and not Path(r["library"]).resolve().is_relative_to(Path(library).resolve()):
            raise RuntimeError(f"a worker imported vinepaper from {r['library']}, not from {library}: "
                               "the timing would not be of that code")
    return rows


def export_tree(rev: str, dest: Path) -> Path:
    """The library and data files of commit ``rev`` of this repository, unpacked under ``dest`` (for timing the
    code as it was). Needs a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        archive = subprocess.run(["git", "-C", str(root), "archive", rev, "vinepaper", "data"], check=True,
                                 capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        raise SystemExit(f"--before {rev}: cannot read that commit of {root} with git "
                         f"({detail.decode(errors='replace').strip() or exc}); pass a commit of this clone") from None
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:  # git's own archive of this repository
        if hasattr(tarfile, "data_filter"):  # Python >= 3.11.4
            tar.extractall(dest, filter="data")
        else:
            tar.extractall(dest)
    return dest


def before_after(rev: str, algos, seconds: float, n_envs: int, profile: str, learning_starts: int, *,
                 threads: int = 1, repeats: int = 2, precisions=("fp32", "bf16")) -> list[dict]:
    """Environment steps/s of commit ``rev``'s code (float32, the profile's other settings) against this tree's,
    in each of ``precisions``, timed alternately ``repeats`` times in this one run, ``threads`` threads each (as a
    campaign run): the ratio is what the changes since ``rev`` buy. ``rev`` must know ``precision`` (c6c82c7 on)."""
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = str(export_tree(rev, Path(tmp)))
        for algo in algos:
            rates: dict[str, list[float]] = {}
            for _ in range(repeats):
                for label, path, prec in [(f"{rev} fp32", old, "fp32")] + [(f"now {p}", None, p) for p in precisions]:
                    r = _results([_child(algo, seconds, n_envs, profile, learning_starts, threads=threads,
                                         pythonpath=path, precision=prec)], library=path)[0]
                    rates.setdefault(label, []).append(r["env_steps_per_s"])
            base = float(np.mean(rates[f"{rev} fp32"]))
            for label, v in rates.items():
                rows.append({"algo": algo, "code": label, "env_steps_per_s": float(np.mean(v)),
                             "runs": [float(x) for x in v], "vs_before": float(np.mean(v)) / base})
    return rows


def _write_json(path: str | None, figures: dict) -> None:
    """``--json PATH``: the printed figures, also as JSON (nothing without a path)."""
    if path:
        with open(path, "w") as fh:
            json.dump(figures, fh, indent=2)


def _record(args, name: str, rows: list[dict], columns, what: str, threads=None, note: str = "") -> None:
    """``--write DIR``: ``rows`` as the measurement record ``DIR/<name>.csv`` / ``.md`` (nothing without it)."""
    if args.write:
        from vinepaper import measurements

        measurements.write(args.write, name, rows, columns,
                           measurements.stamp("benchmarks/bench_training.py", threads, args.load) + "; " + what,
                           note=note)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0, help="training wall time per algorithm")
    ap.add_argument("--algos", nargs="+", default=["ppo", "sac", "td3", "sac_ff", "td3_ff"])
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--profile", default="quick", help="whose hyperparameters (batch size, update rate) to time")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    ap.add_argument("--learning-starts", type=int, default=2000, help="off-policy warm-up before timing")
    ap.add_argument("--repeats", type=int, default=300, help="predict calls per inference figure")
    ap.add_argument("--side-by-side", action="store_true",
                    help="time one run alone and two at once, with one thread each and with the defaults")
    ap.add_argument("--precision", action="store_true",
                    help="time recurrent SAC/TD3 with fp32 and with bf16 updates, one after the other in this run")
    ap.add_argument("--before", metavar="REV", default=None,
                    help="time commit REV's code against this tree's (fp32 and bf16), alternately, one thread each")
    ap.add_argument("--threads", type=int, default=1, help="threads per timed run with --before and --kernels")
    ap.add_argument("--before-repeats", type=int, default=2, help="alternating timings per code with --before")
    ap.add_argument("--kernels", action="store_true",
                    help="time each LSTM of the recurrent agents alone (fp32, bf16) and the twin critics' grouped")
    ap.add_argument("--batch", type=int, default=32, help="sequences per LSTM call with --kernels (quick: 32)")
    ap.add_argument("--seq-len", type=int, default=10, help="steps per sequence with --kernels")
    ap.add_argument("--kernel-repeats", type=int, default=100, help="timed calls per figure with --kernels")
    ap.add_argument("--write", default=None, metavar="DIR", help="also write the figures as a measurement record")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--worker-precision", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        _worker(args.algos[0], args.seconds, args.n_envs, args.profile, args.learning_starts, args.worker_precision)
        return
    from vinepaper.measurements import fixed, load_average, text, times
    from vinepaper.provenance import cpu, cpu_line  # not at the top: --before's workers import an older vinepaper
    from vinepaper.vocabulary import label

    print(cpu_line())
    args.load = load_average()
    if args.before:
        algos = [a for a in args.algos if a in ("sac", "td3", "td3_bc")] or args.algos
        print(f"before/after: commit {args.before} against this tree, profile {args.profile}, {args.n_envs} robots, "
              f"{args.seconds} s per timing, {args.threads} thread(s) each, {args.before_repeats} alternating timings")
        print(f"{'algo':7s} {'code':>16s} {'env steps/s':>12s} {'vs before':>10s}  timings")
        rows = before_after(args.before, algos, args.seconds, args.n_envs, args.profile, args.learning_starts,
                            threads=args.threads, repeats=args.before_repeats)
        for r in rows:
            print(f"{r['algo']:7s} {r['code']:>16s} {r['env_steps_per_s']:12,.0f} {r['vs_before']:9.2f}x  "
                  + " ".join(f"{x:,.0f}" for x in r["runs"]))
        _write_json(args.json, {"before_after": rows, "before": args.before})
        return
    if args.precision:
        print(f"precision: recurrent agents' updates in float32 and in bfloat16 autocast, profile {args.profile}, "
              f"{args.n_envs} robots, {args.seconds} s each, {torch.get_num_threads()} threads")
        print(f"{'algo':6s} {'fp32 env steps/s':>17s} {'bf16 env steps/s':>17s} {'speed-up':>9s}")
        out = []
        for algo in [a for a in args.algos if a in ("sac", "td3")]:
            fp32, bf16 = (bench_algo(algo, args.seconds, args.n_envs, "cpu", args.learning_starts, args.profile, p)
                          for p in ("fp32", "bf16"))
            ratio = bf16["env_steps_per_s"] / fp32["env_steps_per_s"]
            out.append({"algo": algo, "fp32": fp32, "bf16": bf16, "speedup": ratio})
            print(f"{algo:6s} {fp32['env_steps_per_s']:17,.0f} {bf16['env_steps_per_s']:17,.0f} {ratio:9.2f}")
        _write_json(args.json, {"precision": out})
        _record(args, "training_precision",
                [{"algo": o["algo"], "fp32": o["fp32"]["env_steps_per_s"], "bf16": o["bf16"]["env_steps_per_s"],
                  "speed_up": o["speedup"]} for o in out],
                [("algo", "agent", label), ("fp32", "float32 env steps/s", fixed(0)),
                 ("bf16", "bfloat16 env steps/s", fixed(0)), ("speed_up", "bf16 / fp32", times)],
                f"profile {args.profile}, {args.n_envs} robots, {args.seconds:g} s each, one after the other",
                threads=torch.get_num_threads())
        return
    if args.kernels:
        torch.set_num_threads(args.threads)  # as one campaign run (--threads, default 1)
        ok, why = bf16_lstm_support()
        precs = ("fp32", "bf16") if ok else ("fp32",)
        dtypes = {"fp32": torch.float32, "bf16": torch.bfloat16}
        peak = {p: matmul_gflops(dtype=dtypes[p]) for p in precs}
        print(f"LSTM kernels: batch {args.batch} sequences of {args.seq_len} steps, forward + backward, "
              f"{torch.get_num_threads()} thread(s); dense 1024^3 matmul "
              + ", ".join(f"{peak[p]:.0f} GFLOP/s {p}" for p in precs))
        print(f"precisions timed: {', '.join(precs)} ({why})")
        print(f"{'network':11s} {'lstm':>8s} {'x':>2s} {'fp32 us':>8s} {'GFLOP/s':>8s} {'bf16 us':>8s} "
              f"{'GFLOP/s':>8s} {'twins grouped / separate: fp32':>31s} {'bf16':>6s}")
        rows = lstm_kernels(args.batch, args.seq_len, args.kernel_repeats, precs)

        def cell(r, key, fmt, width):
            return f"{r[key]:{width}{fmt}}" if key in r else f"{'-':>{width}s}"

        for r in rows:
            grouped = "".join(f"{r[p + '_grouped_us'] / (2 * r[p + '_us']):{w}.2f}" if p + "_grouped_us" in r
                              else f"{'-':>{w}s}" for p, w in (("fp32", 32), ("bf16", 7))) \
                if "fp32_grouped_us" in r else ""
            print(f"{r['network']:11s} {r['lstm']:>8s} {r['count']:2d} {r['fp32_us']:8.0f} {r['fp32_gflops']:8.1f} "
                  f"{cell(r, 'bf16_us', '.0f', 8)} {cell(r, 'bf16_gflops', '.1f', 8)}{grouped}")
        for name in ("SAC critic", "TD3 critic"):
            mine = [r for r in rows if r["network"] == name]
            ratio = {p: sum(r["count"] * r[p + "_grouped_us"] for r in mine)
                     / sum(2 * r["count"] * r[p + "_us"] for r in mine) for p in precs}
            print(f"{name}s grouped into one network: its LSTMs take "
                  + " and ".join(f"{ratio[p]:.2f}x ({p})" for p in precs)
                  + " the time of the two critics' separate LSTMs")
        _write_json(args.json, {"cpu": cpu(), "precisions": list(precs), "bf16_note": why, "matmul_gflops": peak,
                                "lstm_kernels": rows})
        for r in rows:  # the twins as one grouped network against the two networks' separate time
            r.update({f"{p}_grouped_ratio": r[p + "_grouped_us"] / (2 * r[p + "_us"]) for p in precs
                      if p + "_grouped_us" in r})
        cols = [("network", "network", text), ("lstm", "LSTM", text), ("count", "count", text),
                *((f"{p}_{k}", f"{p} {h}", fmt) for p in precs
                  for k, h, fmt in (("us", "µs", fixed(0)), ("gflops", "GFLOP/s", fixed(1)),
                                    ("grouped_ratio", "twins grouped / separate", times)))]
        _record(args, "training_kernels", rows, cols,
                f"each LSTM alone, batch {args.batch} sequences of {args.seq_len} steps, forward + backward; dense "
                "1024^3 matmul " + ", ".join(f"{peak[p]:.0f} GFLOP/s {p}" for p in precs) + f"; {why}",
                threads=torch.get_num_threads())
        return
    if args.side_by_side:
        print(f"side by side: {args.algos[0]}, profile {args.profile}, {args.n_envs} robots, {args.seconds} s each")
        print(f"{'threads':>8s} {'runs':>5s} {'env steps/s each':>17s} {'total':>8s} {'each vs alone':>14s}")
        rows = side_by_side(args.algos[0], args.seconds, args.n_envs, args.profile, args.learning_starts)
        alone = {r["threads"]: r["env_steps_per_s_each"] for r in rows if r["runs"] == 1}
        for r in rows:
            print(f"{r['threads']:8d} {r['runs']:5d} {r['env_steps_per_s_each']:17,.0f} "
                  f"{r['env_steps_per_s_total']:8,.0f} {r['env_steps_per_s_each'] / alone[r['threads']]:14.2f}")
        two = {r["threads"]: r["env_steps_per_s_each"] for r in rows if r["runs"] == 2}
        print(f"two runs at once: one thread each {max(two.values()) / min(two.values()):.1f}x faster each than "
              f"{max(alone)} threads each" if two[1] >= two[max(alone)] else "two runs at once: the defaults win")
        _write_json(args.json, {"side_by_side": rows})
        for r in rows:
            r["vs_alone"] = r["env_steps_per_s_each"] / alone[r["threads"]]
        _record(args, "training_side_by_side", rows,
                [("threads", "threads per run", text), ("runs", "runs at once", text),
                 ("env_steps_per_s_each", "env steps/s each", fixed(0)),
                 ("env_steps_per_s_total", "total", fixed(0)), ("vs_alone", "each vs alone", times)],
                f"{args.algos[0]}, profile {args.profile}, {args.n_envs} robots, {args.seconds:g} s each")
        return
    from stable_baselines3.common.utils import get_device

    device = str(get_device(args.device))
    peak = matmul_gflops(device=device)
    print(f"vinepaper training benchmark: profile {args.profile}, device {device}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, dense matmul {peak:.1f} GFLOP/s")
    rows = []
    print(f"{'algo':8s} {'env steps/s':>12s} {'grad steps/s':>13s} {'GFLOP/update':>13s} {'achieved GFLOP/s':>17s} "
          f"{'allowed grad/s':>15s} {'infer b1 [us]':>14s} {'infer b64 [us]':>15s}")
    for algo in args.algos:
        r = bench_algo(algo, args.seconds, args.n_envs, device, args.learning_starts, args.profile)
        r["inference_us_b1"] = inference_us(algo, 1, device, args.repeats)
        r["inference_us_b64"] = inference_us(algo, 64, device, args.repeats)
        r["allowed_grad_steps_per_s"] = peak * 1e9 / r["flops_per_update"]
        rows.append(r)
        print(f"{algo:8s} {r['env_steps_per_s']:12,.0f} {r['grad_steps_per_s']:13.2f} "
              f"{r['flops_per_update'] / 1e9:13.3f} {r['grad_steps_per_s'] * r['flops_per_update'] / 1e9:17.2f} "
              f"{r['allowed_grad_steps_per_s']:15.1f} {r['inference_us_b1']:14.0f} {r['inference_us_b64']:15.0f}")
    if not torch.cuda.is_available():
        print("no CUDA device here: the paper profile's GPU gradient-step rate needs a GPU machine "
              "(python benchmarks/bench_training.py --device cuda)")
    _write_json(args.json, {"device": device, "matmul_gflops": peak, "rows": rows})
    for r in rows:
        r["achieved_gflops"] = r["grad_steps_per_s"] * r["flops_per_update"] / 1e9
    _record(args, "training_throughput", rows,
            [("algo", "agent", label), ("env_steps_per_s", "env steps/s", fixed(0)),
             ("grad_steps_per_s", "gradient steps/s", fixed(1)), ("achieved_gflops", "achieved GFLOP/s", fixed(1)),
             ("allowed_grad_steps_per_s", "gradient steps/s the matmul rate allows", fixed(0)),
             ("inference_us_b1", "predict µs (batch 1)", fixed(0)), ("inference_us_b64", "predict µs (batch 64)",
                                                                     fixed(0))],
            f"profile {args.profile}, {args.n_envs} robots, {args.seconds:g} s per agent, device {device}, dense "
            f"matmul {peak:.0f} GFLOP/s", threads=torch.get_num_threads())


if __name__ == "__main__":
    main()
