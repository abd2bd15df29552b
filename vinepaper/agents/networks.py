"""The agents' networks, with exactly the shapes that give the paper's parameter counts (docs/model.md#agents).

Recurrent modules take ``(batch, seq, features)`` tensors and an optional state and return
``(output, state)``; a state is a tuple of ``(h, c)`` pairs, one per LSTM layer, each ``(1, batch, hidden)``.
``None`` means zeros (an episode start).

Every module takes ``memory=True``; ``memory=False`` is the memory ablation (docs/model.md#memory-ablation): the same
layers and parameters, but every LSTM starts each step from a zero state, so an output depends on that step's
input only (a ``(batch, seq)`` input runs as ``batch * seq`` sequences of one step; the incoming state is ignored).
"""

from __future__ import annotations

import torch
from torch import nn

from vinepaper.sim.layout import ACTION_DIM as ACT_DIM
from vinepaper.sim.layout import ACTION_LIMIT, OBS_DIM


def _mlp(sizes, act=nn.ReLU, last_act=True):
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if last_act or i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def head(layer: nn.Linear, h: torch.Tensor) -> torch.Tensor:
    """An output layer in float32 even inside bf16 autocast (``precision="bf16"``): Q-values and action means
    keep full precision where they enter the losses; a no-op in float32 and float64 (evaluation's exact
    inference, :mod:`vinepaper.agents.exact`)."""
    if h.dtype == layer.weight.dtype:
        return layer(h)
    with torch.autocast(h.device.type, enabled=False):
        return layer(h.to(layer.weight.dtype))


class RecurrentBlock(nn.Module):
    """A chain of (Linear + ReLU) and LSTM layers, e.g. ``["fc128", "lstm128", "fc64"]``."""

    def __init__(self, in_dim: int, spec: list[str], memory: bool = True) -> None:
        super().__init__()
        self.memory = memory
        self.layers = nn.ModuleList()
        self.kinds = []
        d = in_dim
        for item in spec:
            kind, size = item.rstrip("0123456789"), int(item.lstrip("fclstm"))
            if kind == "fc":
                self.layers.append(nn.Sequential(nn.Linear(d, size), nn.ReLU()))
            elif kind == "lstm":
                self.layers.append(nn.LSTM(d, size, batch_first=True))
            else:
                raise ValueError(f"unknown layer {item!r}: use fcN or lstmN")
            self.kinds.append(kind)
            d = size
        self.out_dim = d

    def forward(self, x: torch.Tensor, state=None):
        new_state = []
        k = 0
        for kind, layer in zip(self.kinds, self.layers, strict=True):
            if kind == "fc":
                x = layer(x)
            elif not self.memory:
                b, t = x.shape[:2]
                x, (h, c) = layer(x.reshape(b * t, 1, x.shape[-1]), None)
                x = x.reshape(b, t, -1)
                # the state after each sequence's last step, shaped as with memory (nothing reads it back)
                new_state.append(tuple(v.reshape(1, b, t, -1)[:, :, -1].contiguous() for v in (h, c)))
                k += 1
            else:
                x, s = layer(x, None if state is None else state[k])
                # a batch-first LSTM returns a transposed view; a linear layer whose weights take no gradient
                # (target networks, the critic inside the actor loss) runs that as one product per sequence.
                # A no-op for one step at a time (acting), where the view is already contiguous
                x = x.contiguous()
                new_state.append(s)
                k += 1
        return x, tuple(new_state)


class SACActor(nn.Module):
    """FC 256 + ReLU, LSTM 128, FC 128 + ReLU, then mean (FC 4, tanh, x10) and std (FC 4, softplus) heads.

    The mean head bounds the Gaussian's mean to +-10 N m as the paper's; the sampled action is squashed by
    ``tanh`` and scaled by 10 (SAC's usual change of variables), so actions stay inside [-10, 10]^4.
    """

    def __init__(self, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM, scale: float = ACTION_LIMIT,
                 memory: bool = True) -> None:
        super().__init__()
        self.body = RecurrentBlock(obs_dim, ["fc256", "lstm128", "fc128"], memory)
        self.mean = nn.Linear(128, act_dim)
        self.std = nn.Linear(128, act_dim)
        self.scale = scale

    def forward(self, obs, state=None):
        h, state = self.body(obs, state)
        mean = torch.tanh(head(self.mean, h)) * self.scale
        std = nn.functional.softplus(head(self.std, h)) + 1e-4
        return mean, std, state


class SACCritic(nn.Module):
    """obs -> FC 256 + ReLU and action -> FC 256 + ReLU, summed, LSTM 128, FC 128 + ReLU, FC 1."""

    def __init__(self, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM, memory: bool = True) -> None:
        super().__init__()
        self.obs_fc = nn.Sequential(nn.Linear(obs_dim, 256), nn.ReLU())
        self.act_fc = nn.Sequential(nn.Linear(act_dim, 256), nn.ReLU())
        self.trunk = RecurrentBlock(256, ["lstm128", "fc128"], memory)
        self.q = nn.Linear(128, 1)

    def forward(self, obs, act, state=None):
        h, state = self.trunk(self.obs_fc(obs) + self.act_fc(act), state)
        return head(self.q, h).squeeze(-1), state


class TD3Actor(nn.Module):
    """FC 128 + ReLU, LSTM 128, FC 64 + ReLU, FC 4, tanh, x20 (the env clips to +-10 N m)."""

    def __init__(self, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM, scale: float = 20.0) -> None:
        super().__init__()
        self.body = RecurrentBlock(obs_dim, ["fc128", "lstm128", "fc64"])
        self.out = nn.Linear(64, act_dim)
        self.scale = scale

    def forward(self, obs, state=None):
        h, state = self.body(obs, state)
        return torch.tanh(head(self.out, h)) * self.scale, state


class TD3Critic(nn.Module):
    """Obs and action branches (FC 128, LSTM 128, FC 64, LSTM 64, FC 64 each), summed, then LSTM 64, FC 64,
    LSTM 32, FC 32, FC 16 (all FC with ReLU), FC 1."""

    BRANCH = ["fc128", "lstm128", "fc64", "lstm64", "fc64"]

    def __init__(self, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM) -> None:
        super().__init__()
        self.obs_branch = RecurrentBlock(obs_dim, self.BRANCH)
        self.act_branch = RecurrentBlock(act_dim, self.BRANCH)
        self.trunk = RecurrentBlock(64, ["lstm64", "fc64", "lstm32", "fc32", "fc16"])
        self.q = nn.Linear(16, 1)

    def forward(self, obs, act, state=None):
        so, sa, st = (None, None, None) if state is None else state
        ho, so = self.obs_branch(obs, so)
        ha, sa = self.act_branch(act, sa)
        h, st = self.trunk(ho + ha, st)
        return head(self.q, h).squeeze(-1), (so, sa, st)


def count(module: nn.Module) -> int:
    """Trainable parameters of a module."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def policy_step_cost(obs_dim: int = OBS_DIM, hidden=(256, 256), act_dim: int = 4, *, batch: int = 1,
                     repeats: int = 2000, seed: int = 0) -> float:
    """[s] one forward pass of an MLP policy of the given shape (PPO's: 407-256-256-4) on the CPU, batch 1.

    The weights do not change the cost, so an untrained network of the agent's shape measures it.
    """
    import time

    torch.manual_seed(seed)
    layers, d = [], obs_dim
    for h in hidden:
        layers += [torch.nn.Linear(d, h), torch.nn.Tanh()]
        d = h
    layers.append(torch.nn.Linear(d, act_dim))
    net = torch.nn.Sequential(*layers).eval()
    x = torch.zeros(batch, obs_dim)
    with torch.inference_mode():
        for _ in range(50):
            net(x)
        t0 = time.perf_counter()
        for _ in range(repeats):
            net(x)
    return (time.perf_counter() - t0) / repeats
