"""vinepaper: the reproducible companion to *Dynamics-aware local trajectory control of a tracked vineyard
robot via deep reinforcement learning*.

``import vinepaper`` registers the gymnasium environment ``vinepaper/VineyardNav-v0``.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "vinepaper/VineyardNav-v0"
if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="vinepaper.sim.env:VineyardNavEnv", disable_env_checker=False)
