"""One table of every agent (:data:`AGENTS`): its class, memory, default hyperparameters and network shapes, the
check of its name, and :func:`add_agent` for one's own. Agents are built by
:func:`vinepaper.agents.factory.make_agent`, their hyperparameters checked by :mod:`.hyper`, and stored by
:mod:`.agentfile` (whole agents) and :mod:`.policyfile` (policies).

| name | algorithm | memory |
|---|---|---|
| ``ppo`` | Stable-Baselines3 PPO, actor 407-256-256-4, critic 407-256-256-1 (the paper's) | none |
| ``sac`` | :class:`~vinepaper.agents.recurrent.RecurrentSAC` (the paper's) | LSTM |
| ``sac_nomem`` | :class:`~vinepaper.agents.recurrent.RecurrentSACNoMemory` (ablation: LSTM state zeroed) | removed |
| ``td3`` | :class:`~vinepaper.agents.recurrent.RecurrentTD3` (the paper's) | LSTM |
| ``sac_ff`` | Stable-Baselines3 SAC, 256-256 MLPs (ablation) | none |
| ``td3_ff`` | Stable-Baselines3 TD3, 256-256 MLPs (ablation) | none |
| ``recurrent_ppo`` | sb3-contrib RecurrentPPO, LSTM 128 (ablation) | LSTM |
| ``sac_residual`` | :class:`~vinepaper.agents.residual.ResidualSAC` on weighted A*'s path: tracker + residual | none |
| ``sac_path`` | :class:`~vinepaper.agents.residual.PathSAC` on weighted A*'s path: the torques alone | none |

The last two are path-conditioned (``AgentSpec.path``; beyond the paper, ``docs/model.md#path-conditioned``): they
see the MDP's observation and weighted A*'s path of their leg, and train in a
:class:`~vinepaper.agents.pathfollow.PathVecEnv`.

Every agent has ``learn(total_timesteps, callback=..., progress_bar=...)``,
``predict(obs, state=None, episode_start=None, deterministic=False) -> (action, state)``, ``save(path)`` and
``Class.load(path, env=...)``.

This module is data and checks: it imports no other agents module, and neither torch nor SB3 until a class is
asked for, so reading a profile or checking an algorithm's name stays cheap.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from vinepaper.sim.layout import ACTION_LIMIT


@dataclass(frozen=True)
class OffPolicyConfig:
    """Hyperparameters shared by the recurrent off-policy agents (the paper's values by default;
    docs/model.md#agents)."""

    learning_rate: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005  # soft target update every gradient step
    batch_size: int = 2048  # sequences per mini-batch
    seq_len: int = 10  # steps per sequence
    buffer_size: int = 1_000_000
    learning_starts: int = 5000  # random-action warm-up steps (all robots together)
    train_freq: int = 1  # vector-env steps between updates
    gradient_steps: int = 1  # updates per train_freq
    max_grad_norm: float = 1.0
    precision: str = "fp32"  # the updates' arithmetic: "fp32" (the paper's) or "bf16" (autocast: matmuls and LSTMs in
    # bfloat16, output layers, losses and weights in float32; fast where the CPU has AMX/AVX-512 BF16 or on a GPU)
    action_scale: float = ACTION_LIMIT  # [N m] the env clips to +-action_scale (eq. 7)
    # SAC
    target_entropy: float = -4.0
    init_alpha: float = 1.0
    # TD3
    actor_scale: float = 20.0  # [N m] the actor's tanh output times this (the paper's x20; the env clips to +-10)
    policy_delay: int = 2
    noise_std: float = 0.5  # [N m] exploration noise, decays per step of each robot
    noise_decay: float = 1e-5  # per control step of one robot (MATLAB's parallel workers each decay their own)
    noise_min: float = 0.05
    target_noise: float = 0.2  # [N m] target policy smoothing
    target_noise_clip: float = 0.5
    # TD3 departures from the paper, all off by default (the paper's TD3): see docs/model.md#exploration
    noise_type: str = "gaussian"  # "gaussian" (the paper's, independent per step) or "ou" (Ornstein-Uhlenbeck)
    ou_theta: float = 0.05  # [1/step] OU mean reversion: correlation time 1 / theta steps (20 steps = 1 s)
    action_penalty: float = 0.0  # weight of mean(relu(|a| - action_scale)^2) / action_scale^2 in the actor loss
    warmup: str = "random"  # who acts during the first learning_starts steps: "random" (the paper's) or "tracker"
    bc_weight: float = 0.0  # TD3+BC: the actor also imitates the warm-up's (demonstration) actions with this weight,
    # its Q term normalised by mean |Q| (Fujimoto & Gu 2021); 0: the paper's actor loss
    # (weighted A* + pure pursuit, vinepaper.agents.demos; make_agent attaches it as warmup_policy)
    bc_batch: int = 0  # sequences per actor update of a demonstration mini-batch of its own for the BC term, drawn
    # from the warm-up's slots only, so imitation keeps its weight as the buffer fills; 0: the BC term covers the
    # demonstration steps that happen to be in the TD mini-batch

    def __post_init__(self) -> None:
        from vinepaper.config import check_fields

        check_fields(self)
        for name in ("batch_size", "seq_len", "buffer_size", "train_freq", "gradient_steps", "policy_delay"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts!r}")
        for name, lo, hi in (("gamma", 0.0, 1.0), ("tau", 0.0, 1.0)):
            if not lo < getattr(self, name) <= hi:
                raise ValueError(f"{name} must be in ({lo}, {hi}], got {getattr(self, name)!r}")
        for name in ("learning_rate", "max_grad_norm", "action_scale", "actor_scale", "init_alpha"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        for name in ("noise_std", "noise_decay", "noise_min", "target_noise", "target_noise_clip"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.noise_type not in ("gaussian", "ou"):
            raise ValueError(f"noise_type must be 'gaussian' or 'ou', got {self.noise_type!r}")
        if not 0.0 < self.ou_theta <= 1.0:
            raise ValueError(f"ou_theta must be in (0, 1], got {self.ou_theta!r}")
        if self.action_penalty < 0:
            raise ValueError(f"action_penalty must be >= 0, got {self.action_penalty!r}")
        if self.bc_weight < 0:
            raise ValueError(f"bc_weight must be >= 0, got {self.bc_weight!r}")
        if self.bc_batch < 0:
            raise ValueError(f"bc_batch must be >= 0, got {self.bc_batch!r}")
        if self.bc_batch and not (self.bc_weight > 0 and self.warmup == "tracker"):
            raise ValueError("bc_batch needs demonstrations to imitate: set bc_weight > 0 and warmup='tracker'")
        if self.precision not in ("fp32", "bf16"):
            raise ValueError(f"precision must be 'fp32' or 'bf16', got {self.precision!r}")
        if self.warmup not in ("random", "tracker"):
            raise ValueError(f"warmup must be 'random' or 'tracker', got {self.warmup!r}")


#: The paper's PPO settings (docs/model.md#agents); ``horizon`` (3000 transitions) is split over the robots.
_PPO = {"horizon": 3000, "batch_size": 512, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.99, "gae_lambda": 0.95,
        "clip_range": 0.2, "ent_coef": 0.01, "max_grad_norm": 1.0}
#: The labelled TD3 variant's departures from the paper's TD3 (docs/model.md#exploration; the sweep's winner,
#: data/profiles.json quick-td3-demobc2): 100 k steps of weighted A* + pure-pursuit demonstrations in the warm-up,
#: and TD3+BC's imitation term with weight 2.5 on a demonstration mini-batch of 32 sequences at every actor update.
_TD3_BC = {"warmup": "tracker", "learning_starts": 100_000, "bc_weight": 2.5, "bc_batch": 32}
#: SB3's feed-forward SAC and TD3 (ablations) with the paper's shared settings.
_OFF = {"learning_rate": 3e-4, "gamma": 0.99, "tau": 0.005, "batch_size": 256, "buffer_size": 1_000_000,
        "learning_starts": 5000}
#: The residual agent's own settings: the residual's bound per motor [N m] (of the +-10 N m the motors have) and the
#: gradient steps its critics learn the tracker's value before its actor moves (vinepaper.agents.residual).
_RESIDUAL = {"bound": 3.0, "critic_warmup": 1000}
#: hyperparameters a path-conditioned agent's environment takes, not its learner
ENV_HYPER = ("bound",)


@dataclass(frozen=True)
class AgentSpec:
    """One algorithm: its class, memory, default hyperparameters and network shapes.

    :param cls: ``"module:Class"``, imported on first use.
    :param recurrent: whether ``predict`` carries a recurrent state.
    :param defaults: default hyperparameters (for ``sac``/``td3``: those of :class:`OffPolicyConfig`).
    :param policy: the SB3 policy alias (SB3 agents only).
    :param policy_kwargs: the SB3 policy's network shapes (SB3 agents only).
    :param networks: ``(actor, critic)`` classes of :mod:`vinepaper.agents.networks` (recurrent SAC/TD3 only):
        the agent has one actor and two critics.
    :param path: ``"residual"`` or ``"path"`` for a path-conditioned agent (:mod:`vinepaper.agents.pathfollow`'s
        modes), else None; a residual agent's ``bound`` [N m] is one of its hyperparameters.
    :param learner: ``"module:function"`` applied to the built learner (SB3 agents only: a faster computation of
        the same update that leaves the policy's class and parameters as they are), or None.
    """

    name: str
    summary: str
    cls: str
    recurrent: bool
    defaults: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    policy: str | None = None
    policy_kwargs: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    networks: tuple[str, str] | None = None
    path: str | None = None
    learner: str | None = None

    def load_class(self):
        module, name = self.cls.split(":")
        return getattr(importlib.import_module(module), name)

    def setup_learner(self, model):
        """``model`` as ``learner`` sets it up (itself where there is none)."""
        if self.learner is None:
            return model
        module, name = self.learner.split(":")
        return getattr(importlib.import_module(module), name)(model)


def _spec(name, summary, cls, recurrent, defaults=None, **kw) -> AgentSpec:
    kw = {k: MappingProxyType(v) if isinstance(v, dict) else v for k, v in kw.items()}
    return AgentSpec(name, summary, cls, recurrent, MappingProxyType(dict(defaults or {})), **kw)


def _offpolicy_defaults() -> dict:
    import dataclasses

    return {f.name: f.default for f in dataclasses.fields(OffPolicyConfig)}


AGENTS: dict[str, AgentSpec] = {s.name: s for s in (
    _spec("ppo", "PPO, feed-forward (the paper's)", "stable_baselines3:PPO", False, _PPO, policy="MlpPolicy",
          policy_kwargs={"net_arch": {"pi": [256, 256], "vf": [256, 256]}}),
    _spec("sac", "recurrent SAC (the paper's)", "vinepaper.agents.recurrent:RecurrentSAC", True,
          _offpolicy_defaults(), networks=("SACActor", "SACCritic")),
    _spec("sac_nomem", "recurrent SAC with its memory removed (ablation: LSTM state reset at every step)",
          "vinepaper.agents.recurrent:RecurrentSACNoMemory", True, _offpolicy_defaults(),
          networks=("SACActor", "SACCritic")),
    _spec("td3", "recurrent TD3 (the paper's)", "vinepaper.agents.recurrent:RecurrentTD3", True,
          _offpolicy_defaults(), networks=("TD3Actor", "TD3Critic")),
    _spec("td3_bc", "recurrent TD3 with demonstrations and TD3+BC (vinepaper's labelled variant)",
          "vinepaper.agents.recurrent:RecurrentTD3BC", True,
          {**_offpolicy_defaults(), **_TD3_BC}, networks=("TD3Actor", "TD3Critic")),
    _spec("sac_ff", "SAC, feed-forward (ablation)", "stable_baselines3:SAC", False, _OFF, policy="MlpPolicy",
          policy_kwargs={"net_arch": [256, 256]}),
    _spec("td3_ff", "TD3, feed-forward (ablation)", "stable_baselines3:TD3", False, _OFF, policy="MlpPolicy",
          policy_kwargs={"net_arch": [256, 256]}),
    _spec("recurrent_ppo", "PPO with an LSTM (ablation)", "sb3_contrib:RecurrentPPO", True, _PPO,
          policy="MlpLstmPolicy", policy_kwargs={"net_arch": {"pi": [256], "vf": [256]}, "lstm_hidden_size": 128},
          learner="vinepaper.agents.lstmpolicy:use_sequence_pass"),
    _spec("sac_residual", "SAC on weighted A*'s path, the tracker's torque plus a learned residual (beyond the paper)",
          "vinepaper.agents.residual:ResidualSAC", False, {**_OFF, **_RESIDUAL}, policy="MlpPolicy",
          policy_kwargs={"net_arch": [256, 256]}, path="residual"),
    _spec("sac_path", "SAC on weighted A*'s path, the torques alone (beyond the paper)",
          "vinepaper.agents.residual:PathSAC", False, _OFF, policy="MlpPolicy",
          policy_kwargs={"net_arch": [256, 256]}, path="path"),
)}
_OWN = frozenset(AGENTS)


def _lists() -> tuple[tuple[str, ...], frozenset[str]]:
    """``(ALGOS, RECURRENT)`` as :data:`AGENTS` holds them now: every name, and those with a recurrent state."""
    return tuple(AGENTS), frozenset(a for a, s in AGENTS.items() if s.recurrent)


ALGOS, RECURRENT = _lists()


def add_agent(spec: AgentSpec) -> None:
    """Put ``spec`` (a new name) into :data:`AGENTS`, after vinepaper's own (the one-call way to add an agent, its
    label and budgets included, is :func:`vinepaper.experiments.registration.register_agent`)."""
    if not isinstance(spec, AgentSpec):
        raise TypeError(f"add an AgentSpec, got {type(spec).__name__}")
    if not isinstance(spec.name, str) or not spec.name.isidentifier() or spec.name in AGENTS:
        raise ValueError(f"an agent's name must be a new identifier, got {spec.name!r} (taken: {', '.join(AGENTS)})")
    global ALGOS, RECURRENT
    AGENTS[spec.name] = spec
    ALGOS, RECURRENT = _lists()


def remove_agent(name: str) -> None:
    """Take out an agent :func:`add_agent` put in (a test's, say); vinepaper's own stay."""
    if name in _OWN:
        raise ValueError(f"{name!r} is one of vinepaper's own agents and stays registered")
    global ALGOS, RECURRENT
    AGENTS.pop(name, None)
    ALGOS, RECURRENT = _lists()


def make_spec(name: str, summary: str, cls: str, *, recurrent: bool = False, defaults: dict | None = None,
              **spec) -> AgentSpec:
    """An :class:`AgentSpec` from plain values (``cls``: ``"module:Class"``; ``spec``: its other fields), each
    checked (its name by :func:`add_agent`), for :func:`add_agent`."""
    if ":" not in str(cls):
        raise ValueError(f"cls is the agent's class as 'module:Class' (e.g. 'stable_baselines3:SAC'), got {cls!r}")
    fields = set(AgentSpec.__dataclass_fields__) - {"name", "summary", "cls", "recurrent", "defaults"}
    if set(spec) - fields:
        raise TypeError(f"no AgentSpec field {sorted(set(spec) - fields)}; use {', '.join(sorted(fields))}")
    return _spec(name, summary, cls, recurrent, defaults, **spec)


def agent_spec(algo: str) -> AgentSpec:
    """The :class:`AgentSpec` of ``algo``; an unknown name lists the known ones."""
    try:
        return AGENTS[algo]
    except (KeyError, TypeError):
        from vinepaper.config import did_you_mean

        raise ValueError(f"unknown algorithm {algo!r}.{did_you_mean(algo, ALGOS)} Use one of {', '.join(ALGOS)}") \
            from None


def path_settings(algo: str, hyper: dict[str, Any] | None = None) -> tuple[str, float] | None:
    """``(mode, bound [N m])`` of a path-conditioned agent (its :class:`~vinepaper.agents.pathfollow.PathVecEnv`'s
    settings) with ``hyper`` over its defaults; None for the paper's kind of agent."""
    spec = agent_spec(algo)
    if spec.path is None:
        return None
    return spec.path, float({**spec.defaults, **(hyper or {})}.get("bound", 3.0))


def check_algo(algo: str) -> str:
    return agent_spec(algo).name


def agent_class(algo: str):
    """The class whose ``load`` restores a saved agent of ``algo``."""
    return agent_spec(algo).load_class()


def _plain(mapping) -> dict:
    """A deep copy of a spec's read-only mapping as plain dicts and lists (what SB3's constructors expect)."""
    import copy

    return copy.deepcopy({k: dict(v) if isinstance(v, MappingProxyType) else v for k, v in mapping.items()})
