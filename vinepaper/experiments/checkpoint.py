"""Checkpoints that resume a training run exactly, as data only.

A checkpoint is a directory ``checkpoints/step-<timesteps>/`` holding

* ``model.safetensors`` — the agent: weights, optimiser states, settings (:func:`save_agent`);
* ``runtime.safetensors`` — everything else the run's future depends on: every robot's MDP state and
  generator, the monitor's running episode returns and lengths, the learning loop's last observation,
  episode starts, recurrent states, exploration noise and counters, and the python, numpy and torch
  generators (:func:`capture`);
* ``replay_buffer.npz`` — the off-policy agents' replay buffer (``allow_pickle=False``).

``checkpoints/state.json`` is written last and names the finished directory, so a run killed while writing a
checkpoint resumes from the previous one. Restoring all of it (:func:`restore`) makes a killed-and-resumed run
write the same episode log and reach the same weights as an uninterrupted one, bit for bit on one machine.
Nothing here is unpickled: the files are :mod:`vinepaper.agents.savefile` tensor files and plain ``.npz``.
"""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import numpy as np
import torch

from vinepaper.agents import savefile
from vinepaper.agents.agentfile import _is_own, load_agent, save_agent
from vinepaper.config import CheckpointError

__all__ = ["MODEL", "RUNTIME", "BUFFER", "save_agent", "load_agent", "capture", "restore", "save_buffer",
           "load_buffer", "write", "prune", "check"]

MODEL, RUNTIME, BUFFER = "model.safetensors", "runtime.safetensors", "replay_buffer.npz"


# ------------------------------------------------------------------------------------------ runtime state

def _global_rngs() -> dict:
    # numpy's legacy global generator: SB3 draws PPO's minibatches and VecEnv seeds from it
    out = {"python": random.getstate(), "numpy": np.random.get_state(legacy=False),  # noqa: NPY002
           "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        out["cuda"] = torch.cuda.get_rng_state_all()
    return out


def _set_global_rngs(data: dict) -> None:
    version, internal, gauss = data["python"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(data["numpy"])  # noqa: NPY002
    torch.set_rng_state(data["torch"])
    if "cuda" in data and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(list(data["cuda"]))


def _monitor(env):
    """``(the VecMonitor or None, the env inside whose runtime a checkpoint keeps)``: the ``VineyardVecEnv``, or
    the ``PathVecEnv`` around it (which keeps its own and the MDP's)."""
    mon, inner = None, env
    while hasattr(inner, "venv") and not hasattr(type(inner), "get_runtime"):
        if hasattr(inner, "episode_returns"):
            mon = inner
        inner = inner.venv
    return mon, inner


def _sb3_loop(model) -> dict:
    rng = getattr(model.action_space, "_np_random", None)
    data = {"last_obs": model._last_obs, "last_episode_starts": model._last_episode_starts,
            "last_original_obs": getattr(model, "_last_original_obs", None), "num_timesteps": int(model.num_timesteps),
            "n_updates": int(model._n_updates), "episode_num": int(model._episode_num),
            "action_space_rng": None if rng is None else rng.bit_generator.state}
    lstm = getattr(model, "_last_lstm_states", None)
    if lstm is not None:  # sb3-contrib's RNNStates(pi=(h, c), vf=(h, c))
        data["lstm"] = (tuple(lstm.pi), tuple(lstm.vf))
    return data


def _set_sb3_loop(model, data: dict) -> None:
    arr = lambda v: None if v is None else np.array(v)  # noqa: E731
    model._last_obs, model._last_episode_starts = arr(data["last_obs"]), arr(data["last_episode_starts"])
    if data.get("last_original_obs") is not None:
        model._last_original_obs = arr(data["last_original_obs"])
    model.num_timesteps, model._n_updates = int(data["num_timesteps"]), int(data["n_updates"])
    model._episode_num = int(data["episode_num"])
    if data.get("action_space_rng") is not None:
        model.action_space.np_random.bit_generator.state = data["action_space_rng"]
    if "lstm" in data:
        from sb3_contrib.common.recurrent.type_aliases import RNNStates

        pi, vf = data["lstm"]
        dev = model.device
        model._last_lstm_states = RNNStates(tuple(t.to(dev) for t in pi), tuple(t.to(dev) for t in vf))


def capture(model, env) -> dict:
    """The run's state beyond the agent's weights and buffer (see the module docstring)."""
    mon, inner = _monitor(env)
    monitor = None if mon is None else {"returns": mon.episode_returns, "lengths": mon.episode_lengths,
                                        "count": int(mon.episode_count)}
    loop = model.get_runtime() if _is_own(model) else _sb3_loop(model)
    warm = getattr(model, "warmup_policy", None)
    warmup = warm.get_runtime() if hasattr(warm, "get_runtime") else None
    return {"env": inner.get_runtime(), "monitor": monitor, "loop": loop, "warmup": warmup, "rngs": _global_rngs()}


def restore(model, env, data: dict) -> None:
    """Put back what :func:`capture` took; call it last before ``learn`` (loading a model reseeds the
    generators)."""
    mon, inner = _monitor(env)
    inner.set_runtime(data["env"])
    if mon is not None and data["monitor"] is not None:
        mon.episode_returns = np.array(data["monitor"]["returns"])
        mon.episode_lengths = np.array(data["monitor"]["lengths"])
        mon.episode_count = int(data["monitor"]["count"])
    (model.set_runtime if _is_own(model) else lambda d: _set_sb3_loop(model, d))(data["loop"])
    warm = getattr(model, "warmup_policy", None)
    if data.get("warmup") is not None and hasattr(warm, "set_runtime"):
        warm.set_runtime(data["warmup"])
    _set_global_rngs(data["rngs"])


# ------------------------------------------------------------------------------------------ replay buffers
_SB3_BUFFER = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_buffer(model, path) -> None:
    from vinepaper.io import atomic_write

    if _is_own(model):
        model.save_replay_buffer(path)
        return
    buf = model.replay_buffer
    arrays = {k: getattr(buf, k) for k in _SB3_BUFFER if getattr(buf, k, None) is not None}
    atomic_write(path, lambda tmp: np.savez(tmp, pos=buf.pos, full=buf.full, **arrays))


def load_buffer(model, path) -> None:
    if _is_own(model):
        model.load_replay_buffer(path)
        return
    buf = model.replay_buffer
    with np.load(path, allow_pickle=False) as data:
        loaded = {}
        for k in _SB3_BUFFER:  # every array checked before any is kept: a refused buffer changes nothing
            if k in data.files:
                if data[k].shape != getattr(buf, k).shape:
                    raise ValueError(f"{path}: {k} of shape {data[k].shape}, expected {getattr(buf, k).shape}")
                loaded[k] = data[k]
        pos, full = data["pos"], data["full"]
    if pos.shape != () or full.shape != () or not 0 <= int(pos) < buf.buffer_size:
        raise ValueError(f"{path}: write position {pos!r} outside 0..{buf.buffer_size - 1}")
    for k, a in loaded.items():
        getattr(buf, k)[...] = a
    buf.pos, buf.full = int(pos), bool(full)


def has_buffer(model) -> bool:
    return _is_own(model) or getattr(model, "replay_buffer", None) is not None


# ------------------------------------------------------------------------------------------- directories
def step_name(timesteps: int) -> str:
    return f"step-{int(timesteps):012d}"


def write(ck: Path, model, env, hyper: dict) -> str:
    """Write a complete checkpoint directory under ``ck``; returns its name (for ``state.json``)."""
    name = step_name(model.num_timesteps)
    final, tmp = ck / name, ck / f".{name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_agent(model, tmp / MODEL, hyper)
    savefile.save(tmp / RUNTIME, capture(model, env), {"kind": "runtime"})
    if has_buffer(model):
        save_buffer(model, tmp / BUFFER)
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
    return name


def prune(ck: Path, keep: str) -> None:
    """Remove every checkpoint but ``keep`` (after ``state.json`` names it), and the old single-file layout."""
    for p in ck.iterdir():
        if p.name == keep or p.name == "state.json":
            continue
        if p.is_dir() and (p.name.startswith("step-") or p.name.startswith(".step-")):
            shutil.rmtree(p, ignore_errors=True)
        elif p.name.startswith(("latest.", "replay_buffer.")):
            p.unlink(missing_ok=True)


def check(ck: Path, state: dict, model_needs_buffer: bool) -> Path:
    """The checkpoint directory ``state.json`` names, complete; otherwise a clear refusal (nothing deleted)."""
    name = state.get("checkpoint")
    d = ck / str(name)
    missing = [f for f in (MODEL, RUNTIME) + ((BUFFER,) if model_needs_buffer else ()) if not (d / f).exists()]
    if missing:
        raise CheckpointError(
            f"{ck / 'state.json'} names checkpoint {name!r}, but {', '.join(str(d / m) for m in missing)} "
            f"{'is' if len(missing) == 1 else 'are'} missing: restore the file(s) to resume, or delete "
            f"{ck} and the run's episodes.csv and eval.csv to start the run over")
    return d
