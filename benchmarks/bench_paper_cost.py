"""What the paper's recurrent SAC and TD3 would cost here: updates/s at the paper's batch (2,048 sequences of 10
steps) in float32 and bfloat16, the acting + environment cost per vector step, and from them the projected wall
time of one ``paper``-profile seed (SAC 4,000 episodes, TD3 7,000; 16 robots; one update per vector step).

    python benchmarks/bench_paper_cost.py                        # ~2 minutes on one thread
    python benchmarks/bench_paper_cost.py --updates 1 --steps 4 --batch 16 --precisions fp32   # tiny (CI)
    python benchmarks/bench_paper_cost.py --write figures/timings   # also the table docs/training.md quotes

The projection: ``vector steps V = episodes x mean episode length / robots`` (the mean length of the committed
``quick`` runs' training episodes of the same agent, over as many episodes as the paper's budget, and, as an upper
bound, the 1,000-step limit); ``wall = V x (acting + env) + V x one update`` (the paper's one update per vector step).
A GPU is timed where torch sees one (``--device cuda``); otherwise the table says it is not measured. Prints a table;
not a pass/fail gate. Other processes on the machine slow every figure: the load average is printed beside them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]


def mean_episode_length(algo: str, episodes: int, root: Path = ROOT) -> tuple[float, int]:
    """The mean length [steps] of the first ``episodes`` training episodes of every committed ``quick`` run of
    ``algo`` (``pretrained/quick/<algo>-seed*/episodes.csv.gz``) and how many runs it rests on; ``(nan, 0)`` if none."""
    import pandas as pd

    lengths = []
    for f in sorted((root / "pretrained" / "quick").glob(f"{algo}-seed*/episodes.csv.gz")):
        lengths.append(pd.read_csv(f)["length"].to_numpy()[:episodes].mean())
    return (float(np.mean(lengths)), len(lengths)) if lengths else (float("nan"), 0)


def _agent(algo: str, precision: str, device: str, n_envs: int, fill: int, batch: int | None = None):
    from vinepaper.agents import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    env = VineyardVecEnv(n_envs, "synthetic", seed=0)
    hyper = {"precision": precision, "buffer_size": max(fill * 2, 20_000), "learning_starts": fill + n_envs,
             **({"batch_size": batch} if batch else {})}
    import warnings

    with warnings.catch_warnings():  # bf16 on a CPU without it is timed on purpose
        warnings.simplefilter("ignore", RuntimeWarning)
        model = make_agent(algo, env, hyper, seed=0, device=device)
    model.learn(fill)  # the warm-up: random actions into the buffer, no update yet
    return model, env


def time_update(model, updates: int) -> float:
    """[s] one gradient update (critics, and the actor where due) on a freshly sampled batch."""
    cfg = model.config
    batch = model.buffer.sample(cfg.batch_size, model.rng)
    with model._precision():
        model._update(batch)  # the first builds the kernels
    t0 = time.perf_counter()
    for _ in range(updates):
        batch = model.buffer.sample(cfg.batch_size, model.rng)
        with model._precision():
            model._update(batch)
        model._n_updates += 1
    if model.device.type == "cuda":
        torch.cuda.synchronize()
    return (time.perf_counter() - t0) / updates


def time_vector_step(model, env, steps: int) -> float:
    """[s] one vector step: the actor's exploring action for every robot (with its LSTM state) and the env step."""
    obs, state, starts = env.reset(), None, np.ones(env.num_envs, bool)
    t0 = time.perf_counter()
    for _ in range(steps):
        action, state = model._explore(obs, state, starts)
        obs, _, starts, _ = env.step(action)
    return (time.perf_counter() - t0) / steps


def _hours(s: float) -> str:
    return "-" if not np.isfinite(s) else f"{s / 3600:,.0f} h" if s >= 36_000 else f"{s / 3600:,.1f} h"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algos", nargs="+", default=["sac", "td3"])
    ap.add_argument("--precisions", nargs="+", default=["fp32", "bf16"])
    ap.add_argument("--updates", type=int, default=5, help="timed updates per figure")
    ap.add_argument("--steps", type=int, default=50, help="timed vector steps per figure")
    ap.add_argument("--device", default="cpu", help="cpu, or cuda where torch sees a GPU")
    ap.add_argument("--batch", type=int, default=None, help="sequences per update (default: the paper's 2,048)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--write", default=None, metavar="DIR", help="also write paper_cost.csv / .md into DIR")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    sys.path.insert(0, str(ROOT))
    from vinepaper.profiles import load_profile
    from vinepaper.provenance import cpu

    prof = load_profile("paper")
    n_envs = prof.n_envs
    info = cpu()
    from vinepaper.measurements import load_average

    load = load_average()
    print(f"CPU: {info.get('model', '?')} ({info['isa']}), {a.threads} thread(s); load average {load:.1f} while "
          f"timing; device {a.device}")
    rows = []
    for algo in a.algos:
        episodes = prof.budget(algo).total_episodes
        length, runs = mean_episode_length(algo, episodes)
        for precision in a.precisions:
            model, env = _agent(algo, precision, a.device, n_envs, fill=16 * n_envs, batch=a.batch)
            t_up = time_update(model, a.updates)
            t_vec = time_vector_step(model, env, a.steps)
            vec = episodes * length / n_envs
            vec_max = episodes * prof.max_steps / n_envs
            rows.append({"algo": algo, "precision": precision, "device": a.device, "batch": model.config.batch_size,
                         "updates_per_s": 1.0 / t_up, "vector_step_ms": 1e3 * t_vec, "episodes": episodes,
                         "mean_episode_steps": length, "length_from_runs": runs,
                         "projected_s": vec * (t_up + t_vec), "projected_s_at_step_limit": vec_max * (t_up + t_vec)})
    head = (f"| agent | precision | device | updates/s (batch {rows[0]['batch'] if rows else '-'}) | acting + env per "
            "vector step | paper budget | mean episode (quick runs) | projected wall time per seed | at the 1000-step "
            "limit |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['algo'].upper()} | {r['precision']} | {r['device']} | {r['updates_per_s']:.2f} | "
                     f"{r['vector_step_ms']:.1f} ms | {r['episodes']:,} episodes | {r['mean_episode_steps']:.0f} steps "
                     f"({r['length_from_runs']} runs) | {_hours(r['projected_s'])} | "
                     f"{_hours(r['projected_s_at_step_limit'])} |")
    if not torch.cuda.is_available():
        lines.append("| SAC, TD3 | fp32 | GPU | not measured: no GPU was available | | | | | |")
    table = "\n".join(lines)
    print(table)
    if a.write:
        import pandas as pd

        from vinepaper.io import atomic_write, write_text

        out = Path(a.write)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "paper_cost.csv", lambda tmp: pd.DataFrame(rows).to_csv(tmp, index=False))
        from vinepaper.measurements import stamp as measured_by

        stamp = measured_by("benchmarks/bench_paper_cost.py", a.threads, load) + f"; device {a.device}"
        write_text(out / "paper_cost.md", stamp + "\n\n" + table + "\n")
    return {"rows": rows, "table": table}


if __name__ == "__main__":
    main()
