"""vinepaper: the reproducible companion to *Dynamics-aware local trajectory control of a tracked vineyard
robot via deep reinforcement learning*.

``import vinepaper`` registers the gymnasium environment ``vinepaper/VineyardNav-v0``
(``gymnasium.make("vinepaper:vinepaper/VineyardNav-v0")`` imports it on the way); ``gymnasium.make_vec`` of it
gives the native batched env, :class:`vinepaper.agents.vecenv.VineyardVectorEnv`; ``vinepaper.load_pretrained("sac",
seed=0)`` a committed policy.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "vinepaper/VineyardNav-v0"
if ENV_ID not in registry:
    # gymnasium.make gives one robot; gymnasium.make_vec(ENV_ID, num_envs=N) the native batched env
    register(id=ENV_ID, entry_point="vinepaper.sim.env:VineyardNavEnv",
             vector_entry_point="vinepaper.agents.vecenv:VineyardVectorEnv", disable_env_checker=False)


def __getattr__(name: str):
    if name == "load_pretrained":  # lazily: importing vinepaper stays cheap (no torch)
        from vinepaper.experiments.pretrained import load_pretrained

        return load_pretrained
    raise AttributeError(f"module 'vinepaper' has no attribute {name!r}")


# last, with the package complete: the modules of one's own named in VINEPAPER_PLUGINS register what they add
from vinepaper.vocabulary import load_plugins as _load_plugins  # noqa: E402

_load_plugins()
