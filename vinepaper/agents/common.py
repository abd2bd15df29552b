"""The small pieces vinepaper's recurrent off-policy agents share: their memory at acting time, its reset at
episode starts, the training windows, the optimiser and target updates, wrapping an env as SB3 does, and the name
of an agent file."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import NamedTuple

import torch


class RecurrentState(NamedTuple):
    """The actor's memory between calls of :meth:`RecurrentOffPolicy.predict` (as sb3-contrib's ``RNNStates``).

    :param lstm: one ``(h, c)`` pair per LSTM layer of the actor, each ``(1, n_robots, hidden)``.
    """

    lstm: tuple


@functools.lru_cache(maxsize=1)
def _warn_if_bf16_emulated() -> None:
    """Once per process: bf16 updates on a CPU without native bfloat16 (AVX-512 BF16 or AMX) still train, but
    slower than float32 (docs/training.md, "Faster updates", per CPU kind)."""
    from vinepaper.provenance import cpu

    isa = cpu()["isa"]
    if isa not in ("AMX", "AVX-512 BF16"):
        warnings.warn(f"precision='bf16' on a CPU without native bfloat16 ({isa}): the updates are emulated and run "
                      "slower than with precision='fp32' here (docs/training.md: measured figures per CPU kind)",
                      RuntimeWarning, stacklevel=3)


def _zero_where(state, starts: torch.Tensor):
    """Zero the recurrent state of the robots that start an episode (``starts`` ``(n,)`` bool)."""
    if state is None:
        return None
    keep = (~starts).float().view(1, -1, 1)
    return tuple(_zero_tuple(s, keep) for s in state)


def _layers(state):
    """The per-layer states inside ``state`` (a :class:`RecurrentState`, or None for zeros)."""
    if state is None or isinstance(state, RecurrentState):
        return None if state is None else state.lstm
    raise TypeError(f"state must be the RecurrentState that predict returned, or None; got {type(state).__name__}")


def _zero_tuple(s, keep):
    if s is None:
        return None
    if isinstance(s, tuple) and len(s) == 2 and isinstance(s[0], torch.Tensor):
        return (s[0] * keep, s[1] * keep)
    return tuple(_zero_tuple(x, keep) for x in s)


def _windows(obs: torch.Tensor, L: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``o_0 .. o_{L-1}`` and ``o_1 .. o_L`` of ``obs (B, L + 1, d)`` as contiguous tensors: a linear layer whose
    weights take no gradient (target networks, the critics inside the actor loss) runs a strided input as a
    batched product with its weight expanded per sequence, 1.7x slower than one matrix product."""
    return obs[:, :L].contiguous(), obs[:, 1:].contiguous()


def _adam(params, lr: float) -> torch.optim.Adam:
    """Adam as SB3 makes it, in one fused kernel per step (``fused=True``, on the CPU too since torch 2.4) instead
    of a Python loop of small kernels per weight tensor."""
    return torch.optim.Adam(params, lr=lr, fused=True)


@torch.no_grad()
def _polyak(net: torch.nn.Module, target: torch.nn.Module, tau: float) -> None:
    """SB3's ``polyak_update`` (``target <- (1 - tau) target + tau net``, the same two operations per tensor) as two
    calls over all tensors at once."""
    t = list(target.parameters())
    torch._foreach_mul_(t, 1.0 - tau)
    torch._foreach_add_(t, list(net.parameters()), alpha=tau)


def _wrap_env(env):
    """``env`` as the VecEnv the learning loop steps: a VecEnv as it is; a gymnasium env (or an env id, made with
    ``gymnasium.make``) in a ``Monitor`` and a one-env ``DummyVecEnv``, as SB3's algorithms wrap one."""
    if env is None:
        return None
    from stable_baselines3.common.vec_env import VecEnv

    if isinstance(env, VecEnv):
        return env
    import gymnasium as gym

    if isinstance(env, str):
        env = gym.make(env)
    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium env, an env id or an SB3 VecEnv, got {type(env).__name__}")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: Monitor(env)])


def own_name(path) -> Path:
    """The name a vinepaper agent file gets for ``path``: ``.safetensors`` in place of SB3's ``.zip``, or appended
    when the name has no suffix (as SB3 appends ``.zip``)."""
    path = Path(path)
    if path.suffix == ".zip":
        return path.with_suffix(".safetensors")
    return path if path.suffix else path.with_name(path.name + ".safetensors")
