"""Building agents by name: :func:`make_agent` makes a complete agent of any algorithm of
:data:`vinepaper.agents.registry.AGENTS` (its warm-up demonstrator included), and :func:`parameter_count` sizes
one as the paper counts. Files are :mod:`.agentfile`'s and :mod:`.policyfile`'s."""

from __future__ import annotations

from typing import Any

from vinepaper.agents.hyper import _activation, _check_sb3_hyper
from vinepaper.agents.registry import ENV_HYPER, OffPolicyConfig, _plain, agent_spec, path_settings


def make_agent(algo: str, env, hyper: dict[str, Any] | None = None, *, seed: int = 0, device: str = "auto",
               tensorboard_log: str | None = None):
    """A new, complete agent of ``algo`` on ``env`` (an SB3 VecEnv) with ``hyper`` overriding its defaults: what
    the name means, so ``make_agent("td3_bc", env).learn(n)`` is TD3 with the tracker's demonstrations in its
    warm-up and the BC term (an agent whose ``warmup`` is ``"tracker"`` gets its
    :class:`~vinepaper.agents.demos.TrackerWarmup` here).

    Unknown hyperparameter names are rejected (by the dataclass config or by SB3's constructor).
    """
    spec = agent_spec(algo)
    if hyper is not None and not isinstance(hyper, dict):
        raise TypeError(f"hyper must be a dict of hyperparameters, got {type(hyper).__name__}")
    if not (hasattr(env, "num_envs") and hasattr(env, "observation_space")):
        raise TypeError(f"env must be an SB3 VecEnv (vinepaper.agents.vecenv.VineyardVecEnv(n, 'synthetic'), or "
                        f"stable_baselines3.common.env_util.make_vec_env), got {type(env).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    cls = spec.load_class()
    hyper = dict(hyper or {})
    if spec.networks is not None:
        from vinepaper.config import from_dict

        if getattr(cls, "algo", None) != spec.name:  # its files record the class's name, and are read by it
            raise TypeError(f"{algo}: a recurrent agent's class names its algorithm, and {spec.cls} names "
                            f"{getattr(cls, 'algo', None)!r}: subclass it with algo = {spec.name!r}")

        return complete(cls(env, from_dict(OffPolicyConfig, {**spec.defaults, **hyper}), seed=seed, device=device,
                            tensorboard_log=tensorboard_log))
    act = _activation(hyper.pop("activation", "relu"))
    _check_sb3_hyper(algo, hyper)
    kw = {**spec.defaults, **hyper}
    if spec.path is not None:  # its environment's settings are not its learner's
        from vinepaper.agents.pathfollow import PATH_DIM, observation_space

        for key in ENV_HYPER:
            kw.pop(key, None)
        if env.observation_space.shape != observation_space().shape:
            raise TypeError(f"{algo} is path-conditioned: give it a vinepaper.agents.pathfollow.PathVecEnv (the MDP's "
                            f"observation and {PATH_DIM} path features; factory.agent_env makes one), not an env of "
                            f"{env.observation_space.shape}")
    if "horizon" in kw:  # on-policy: the horizon (transitions per update) is split over the robots
        kw["n_steps"] = max(kw.pop("horizon") // env.num_envs, 2)
    policy_kwargs = {**_plain(spec.policy_kwargs), "activation_fn": act}
    model = cls(spec.policy, env, policy_kwargs=policy_kwargs, seed=seed, device=device,
                tensorboard_log=tensorboard_log, verbose=0, **kw)
    model.algo = spec.name  # what its files record (two agents may share an SB3 class: sac_ff and a registered one)
    if spec.path is not None:  # how its actions become torques: what its policy file records
        model.path_settings = path_settings(algo, hyper)
    return spec.setup_learner(model)


def agent_env(algo: str, venv, hyper: dict[str, Any] | None = None):
    """The env ``algo`` trains and acts in over the batched MDP ``venv`` (a ``VineyardVecEnv``): ``venv`` itself, or
    for a path-conditioned agent the :class:`~vinepaper.agents.pathfollow.PathVecEnv` around it with the agent's
    mode and bound (``hyper`` over its defaults)."""
    how = path_settings(algo, hyper)
    if how is None:
        return venv
    from vinepaper.agents.pathfollow import PathVecEnv

    return PathVecEnv(venv, how[0], bound=how[1])


def parameter_count(algo: str) -> int:
    """Trainable parameters of the agent as the paper counts them: actor plus critics, without target copies
    (and without SAC's entropy temperature). ``sac`` 0.96 M, ``td3`` 1.11 M, ``ppo`` 0.34 M."""
    import torch

    from vinepaper.agents import networks

    spec = agent_spec(algo)
    if spec.networks is not None:
        actor, critic = (getattr(networks, n) for n in spec.networks)
        return networks.count(actor()) + 2 * networks.count(critic())
    from vinepaper.sim.env import action_space, observation_space
    from vinepaper.sim.mdp import MDPParams

    cls = spec.load_class()
    spaces = (observation_space(), action_space(MDPParams()))
    if spec.path is not None:
        from vinepaper.agents import pathfollow

        spaces = (pathfollow.observation_space(), pathfollow.action_space())
    policy = cls.policy_aliases[spec.policy](*spaces, lambda _: 3e-4,
                                             **{**_plain(spec.policy_kwargs), "activation_fn": torch.nn.ReLU})
    if hasattr(policy, "actor") and hasattr(policy, "critic"):  # SB3's SAC and TD3 keep target copies too
        return networks.count(policy.actor) + networks.count(policy.critic)
    return networks.count(policy)


def complete(model):
    """``model`` with what its settings imply beyond its weights: a recurrent off-policy agent whose ``warmup`` is
    ``"tracker"`` gets its :class:`~vinepaper.agents.demos.TrackerWarmup` (made or loaded: a resumed run inside the
    warm-up goes on with its demonstrator). Returns ``model``."""
    config = getattr(model, "config", None)
    if getattr(config, "warmup", None) == "tracker" and getattr(model, "warmup_policy", None) is None:
        from vinepaper.agents.demos import TrackerWarmup

        model.warmup_policy = TrackerWarmup()
    return model
