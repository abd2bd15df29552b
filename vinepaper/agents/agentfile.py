"""A whole agent (weights, optimiser states, settings) as one data-only file, for every algorithm.

Recurrent SAC and TD3 write their own (:meth:`RecurrentOffPolicy.save`); the SB3 agents' parameters
(``get_parameters()``: the policy's and every optimiser's state dicts, plus tensors such as SAC's
``log_ent_coef``) go into a :mod:`vinepaper.agents.savefile` file with the hyperparameters that rebuild the
agent through :func:`vinepaper.agents.factory.make_agent`. Unlike SB3's ``save``/``load`` (a zip whose
``":serialized:"`` entries are unpickled), loading runs nothing from the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vinepaper.agents import savefile
from vinepaper.agents.registry import agent_spec


def _is_own(model) -> bool:
    return hasattr(model, "get_runtime")  # vinepaper's recurrent SAC / TD3


def save_agent(model, path, hyper: dict[str, Any]) -> Path:
    """The agent's weights, optimiser states and settings as a data-only file (any algorithm)."""
    if _is_own(model):
        return model.save(path)
    from stable_baselines3.common.save_util import recursive_getattr

    from vinepaper.agents.policyfile import _sb3_algo

    _, var_names = model._get_torch_save_params()

    tree = {"params": model.get_parameters(), "vars": {n: recursive_getattr(model, n) for n in var_names}}
    meta = {"kind": "agent", "algo": getattr(model, "algo", None) or _sb3_algo(model), "hyper": dict(hyper),
            "seed": model.seed, "n_envs": int(model.n_envs), "num_timesteps": int(model.num_timesteps),
            "n_updates": int(model._n_updates), "episode_num": int(model._episode_num)}
    return savefile.save(path, tree, meta)


def load_agent(algo: str, path, env=None, device: str = "auto"):
    """An agent from :func:`save_agent` (``env`` attached to train on; without one, to act)."""
    spec = agent_spec(algo)
    path = Path(path)
    if spec.networks is not None:
        from vinepaper.agents.factory import complete

        return complete(spec.load_class().load(path, env=env, device=device))
    meta = savefile.read_meta(path)["meta"]
    if meta.get("kind") != "agent" or meta.get("algo") != spec.name:
        raise savefile.SaveFileError(f"{path} holds a {meta.get('algo')!r} {meta.get('kind')!r}, not a {algo} agent")
    from stable_baselines3.common.save_util import recursive_getattr

    from vinepaper.agents.factory import agent_env, make_agent

    hyper = dict(meta["hyper"])
    if env is None:  # to act: any env of the right spaces; no replay memory
        from vinepaper.agents.vecenv import VineyardVecEnv

        env = agent_env(spec.name, VineyardVecEnv(int(meta["n_envs"]), "synthetic", seed=0), hyper)
        if "buffer_size" in hyper or "buffer_size" in spec.defaults:
            hyper["buffer_size"] = 1
    tree, meta = savefile.load(path)
    model = make_agent(spec.name, env, hyper, seed=meta["seed"], device=device)
    try:
        model.set_parameters(tree["params"], exact_match=True, device=model.device)
        for name, value in tree["vars"].items():
            recursive_getattr(model, name).data.copy_(value.to(model.device))
    except (RuntimeError, ValueError, KeyError) as exc:
        raise savefile.SaveFileError(f"{path} does not hold a {algo} agent of vinepaper's shape: "
                                     f"{str(exc).splitlines()[0]}") from None
    model.num_timesteps = int(meta["num_timesteps"])
    model._n_updates = int(meta["n_updates"])
    model._episode_num = int(meta["episode_num"])
    return model
