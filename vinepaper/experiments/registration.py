"""An agent of one's own in one call, :func:`register_agent`: its spec (:func:`vinepaper.agents.registry.add_agent`),
its name in tables, figures and the command line (:func:`vinepaper.vocabulary.register`) and its budget under each
profile (:func:`vinepaper.profiles.add_budgets`), every part checked before anything is added::

    from vinepaper.experiments.registration import register_agent

    register_agent("sac_wide", "SAC, feed-forward, 512-unit layers", "stable_baselines3:SAC",
                   label="SAC (feed-forward, wide)", policy="MlpPolicy", policy_kwargs={"net_arch": [512, 512]},
                   budgets={"quick": {"total_timesteps": 800000}})

A registration lives in the process that made it. For the command line, the pipeline's steps and the notebooks it
runs (processes of their own), name the module that registers in ``VINEPAPER_PLUGINS`` (comma-separated module
names): ``import vinepaper`` imports each (:func:`vinepaper.vocabulary.load_plugins`).
"""

from __future__ import annotations

from vinepaper import profiles, vocabulary
from vinepaper.agents import registry


def register_agent(name: str, summary: str, cls: str, *, label: str, colour: str | None = None,
                   recurrent: bool = False, defaults: dict | None = None, pipeline: bool = False,
                   budgets: dict[str, dict] | None = None, **spec) -> registry.AgentSpec:
    """Add an agent: ``cls`` (``"module:Class"``; a recurrent agent's class has ``algo = name``) with ``defaults``
    and ``spec``'s ``policy``, ``policy_kwargs``, ``networks``, ``path``, ``learner`` (the
    :class:`~vinepaper.agents.registry.AgentSpec` fields); its ``label`` and ``colour`` in every table, figure and
    the command line's list, ``pipeline``: the pipeline trains it by default where a profile gives it a budget;
    ``budgets``: ``{profile: {"total_timesteps": ..., "hyper": {...}}}`` (a profile's own entry in
    ``data/profiles.json`` wins). Training, evaluation, the benchmark and the tables then take it as one of
    vinepaper's own.

    :raises ValueError: the name is taken or not an identifier, ``cls`` is not ``"module:Class"``.
    :raises TypeError: ``spec`` holds something an ``AgentSpec`` has no field for.
    :raises vinepaper.config.ConfigError: a budget or a profile's name is wrong (named, with the fix).
    """
    if vocabulary.term(name) is not None:
        raise ValueError(f"{name!r} is already in the vocabulary: choose a new name")
    new = registry.make_spec(name, summary, cls, recurrent=recurrent, defaults=defaults, **spec)
    budgets = profiles.check_budgets(name, dict(budgets or {}))
    term = vocabulary.Term(name, label, "agent", False, colour, pipeline)  # checked before anything is added
    registry.add_agent(new)
    vocabulary.register(term)
    profiles.add_budgets(name, budgets)
    return new


def unregister_agent(name: str) -> None:
    """Take back what :func:`register_agent` added (a test's agent, say); vinepaper's own agents stay."""
    registry.remove_agent(name)
    if vocabulary.term(name) is not None:
        vocabulary.unregister(name)
    profiles.remove_budgets(name)
