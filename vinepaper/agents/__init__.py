"""The learned agents: PPO (feed-forward), recurrent SAC and TD3, and ablations, behind one interface
(:mod:`vinepaper.agents.registry`, the table; :mod:`.factory`, the builder; :mod:`.agentfile` and
:mod:`.policyfile`, the files).

Names load lazily: ``import vinepaper.agents`` costs nothing, and torch is imported only when an agent, a
network or the sequence buffer is used (reading a profile or checking an algorithm's name does not need it).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "ALGOS": "registry", "AGENTS": "registry", "AgentSpec": "registry", "RECURRENT": "registry",
    "OffPolicyConfig": "registry", "agent_class": "registry", "agent_spec": "registry", "load_agent": "agentfile",
    "load_policy": ("policyfile", "read_policy"), "make_agent": "factory", "parameter_count": "factory",
    "save_policy": ("policyfile", "write_policy"),
    "RecurrentSAC": "recurrent", "RecurrentTD3": "recurrent", "RecurrentState": "recurrent",
    "SequenceReplayBuffer": "buffers", "VineyardVecEnv": "vecenv",
}
__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        module, attr = _LAZY[name] if isinstance(_LAZY[name], tuple) else (_LAZY[name], name)
        return getattr(importlib.import_module(f"vinepaper.agents.{module}"), attr)
    raise AttributeError(f"module 'vinepaper.agents' has no attribute {name!r}")
