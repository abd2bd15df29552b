"""The learned agents: PPO (feed-forward), recurrent SAC and TD3, and ablations, behind one interface."""

from .buffers import SequenceReplayBuffer
from .recurrent import OffPolicyConfig, RecurrentSAC, RecurrentTD3
from .registry import ALGOS, RECURRENT, agent_class, load_agent, load_policy, make_agent, parameter_count, save_policy

__all__ = ["ALGOS", "RECURRENT", "OffPolicyConfig", "RecurrentSAC", "RecurrentTD3", "SequenceReplayBuffer",
           "agent_class", "load_agent", "load_policy", "make_agent",
           "parameter_count", "save_policy"]
