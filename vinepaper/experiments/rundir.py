"""A training run's directory and its files, read and written here.

A run directory ``runs/<profile>/<algo>-seed<seed>/`` holds:

* ``config.json`` — the resolved configuration (profile, budgets, hyperparameters, map, robots, device);
* ``versions.json`` — Python, torch, SB3, numpy, vinepaper and its git commit;
* ``episodes.csv`` — one row per finished episode (return, length, success, end reason, timesteps);
* ``eval.csv`` — the periodic deterministic evaluation on the training routes;
* ``tb/`` — TensorBoard scalars; ``checkpoints/`` — the latest checkpoint (:mod:`.checkpoint`: agent, runtime
  state, replay buffer; ``state.json`` names it); ``model.safetensors`` (last) and ``best_model.safetensors``
  (best evaluation), all data only;
* ``policy.safetensors`` — the weights acting needs (:mod:`vinepaper.agents.policyfile`), what evaluation reads.

An interrupted run resumes from its last checkpoint exactly: the episode log is cut back to the episodes the
checkpoint had seen and the run goes on as if it had never stopped, so nothing is lost, written twice or
changed.
"""

from __future__ import annotations

import csv
import json
import platform
import subprocess
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.config import CheckpointError
from vinepaper.io import atomic_write

EPISODE_FIELDS = ("episode", "timesteps", "robot", "return", "length", "success", "end_reason")
POLICY_FILE = paths.POLICY_FILE


def model_file(model_or_algo, stem: str) -> str:
    """The file name of a run's full model ``stem`` (``model``, ``best_model``): a data-only ``.safetensors``
    (:func:`vinepaper.experiments.checkpoint.save_agent`) for every algorithm."""
    return stem + ".safetensors"


def versions() -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    from vinepaper import __version__

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=paths.ROOT, capture_output=True, text=True,
                                timeout=5).stdout.strip() or "unknown"
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=paths.ROOT,
                                    capture_output=True, text=True, timeout=5).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "unknown", False
    return {"python": platform.python_version(), "torch": torch.__version__, "stable_baselines3":
            stable_baselines3.__version__, "gymnasium": gymnasium.__version__, "numpy": np.__version__,
            "vinepaper": __version__, "git_commit": commit, "git_dirty": dirty, "machine": platform.machine()}


def save_atomic(model, path: Path, hyper: dict) -> None:
    from vinepaper.experiments.checkpoint import save_agent

    save_agent(model, path, hyper)  # atomic itself (vinepaper.agents.savefile.save)


def episode_counters(extra, n_envs: int, where) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's running episode return and length from a checkpoint's callbacks file, checked."""
    ret, length = np.array(extra["episode_ret"], dtype=np.float64), np.array(extra["episode_len"])
    if ret.shape != (n_envs,) or length.shape != (n_envs,) or length.dtype.kind not in "iu":
        raise ValueError(f"{where}: episode counters of shape {ret.shape}/{length.shape}, expected ({n_envs},)")
    if not np.isfinite(ret).all() or (length < 0).any():
        raise ValueError(f"{where}: episode counters out of range")
    return ret, length.astype(np.int64)


def read_state(path: Path) -> dict:
    """``checkpoints/state.json``, checked: what resuming needs, of the right kinds."""
    try:
        state = json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise CheckpointError(f"{path} is unreadable ({exc}): restore it, or delete {path.parent} and the run's "
                           "episodes.csv and eval.csv to start the run over") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path} is not a checkpoint record (a JSON object); restore it or start over")
    for key in ("timesteps", "episodes", "next_eval", "next_ckpt"):
        v = state.get(key)
        if "checkpoint" in state and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise CheckpointError(f"{path}: {key!r} must be a count >= 0, got {v!r}; restore the file or start over")
    if "checkpoint" in state:
        import re

        name = state["checkpoint"]
        if not isinstance(name, str) or not re.fullmatch(r"step-\d{12}", name):
            raise CheckpointError(f"{path}: 'checkpoint' must name a checkpoint of this run (step-<12 digits>), got "
                               f"{name!r}; restore the file or start over")
        best = state.get("best_success")
        if best is not None and (isinstance(best, bool) or not isinstance(best, int | float)
                                 or not 0.0 <= float(best) <= 1.0):
            raise CheckpointError(f"{path}: 'best_success' must be a success rate in [0, 1] or null, got {best!r}; "
                               "restore the file or start over")
        last = state.get("last_eval")
        if last is not None and (isinstance(last, bool) or not isinstance(last, int) or last < 0):
            raise CheckpointError(f"{path}: 'last_eval' must be a timestep count or null, got {last!r}")
    return state


def check_logs(run: Path, state: dict, total: int | None) -> None:
    """The logs a checkpoint continues: an episode log at least as long as the checkpoint saw, and a budget
    not below what the run already did."""
    n = state["episodes"]
    log = run / "episodes.csv"
    have = max(len(read_rows(log)) - 1, 0) if log.exists() else 0
    if have < n:
        raise CheckpointError(f"{log} has {have} episodes but the checkpoint {state['checkpoint']!r} saw {n}: restore "
                           "the log (resuming would leave a gap), or delete the run directory to start over")
    if total is not None and state["timesteps"] > total:
        raise CheckpointError(f"the run in {run} is at {state['timesteps']:,} timesteps, beyond the budget of "
                           f"{total:,} asked for: ask for at least that many, or train into another --runs-dir")


def read_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def export_policy(run: Path, which: str = "best") -> Path:
    """Write ``policy.safetensors`` in ``run``: the weights acting needs of its best model (by the periodic evaluation
    on the training routes, never on the test scenarios) or, with ``which="last"``, of its final model.

    This small file is what evaluation reads and what ``pretrained/`` keeps.
    """
    from vinepaper.agents import save_policy

    run = Path(run)
    config = json.loads((run / "config.json").read_text())
    algo = config["args"]["algo"]
    src = run / model_file(algo, "best_model" if which == "best" else "model")
    if which == "best" and not src.exists():
        src = run / model_file(algo, "model")
    if not src.exists():
        raise FileNotFoundError(f"{run} has no {src.name}: has the run finished? (vinepaper train resumes it)")
    from vinepaper.experiments.checkpoint import load_agent

    model = load_agent(algo, src, device="cpu")
    dst = run / POLICY_FILE
    atomic_write(dst, lambda tmp: save_policy(model, tmp))
    return dst


def keep_rows(path: Path, keep) -> None:
    """Rewrite a CSV log atomically with its header and the data rows for which ``keep(index, row)`` holds."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    def write(tmp):
        with open(tmp, "w", newline="") as fh:
            csv.writer(fh).writerows(rows[:1] + [r for k, r in enumerate(rows[1:]) if keep(k, r)])

    atomic_write(path, write)


def truncate_episode_log(path: Path, n_episodes: int) -> None:
    """Keep the first ``n_episodes`` episodes (those the checkpoint had seen)."""
    keep_rows(path, lambda k, row: k < n_episodes)


def truncate_eval_log(path: Path, timesteps: int) -> None:
    """Keep the evaluations made up to the checkpoint."""
    keep_rows(path, lambda k, row: int(row[0]) <= timesteps)
