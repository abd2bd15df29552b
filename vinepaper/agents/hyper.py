"""Checking an agent's hyperparameters before anything is built or written: :func:`check_hyper` (names, kinds and
ranges, with the closest known name for a typo; a replay buffer that cannot fit in memory), as
:func:`vinepaper.agents.factory.make_agent` checks them. Reads the table (:mod:`.registry`); imports neither torch
nor SB3 until an SB3 agent's constructor is asked for its parameters' names."""

from __future__ import annotations

import math
from typing import Any

from vinepaper.agents.registry import AGENTS, OffPolicyConfig, agent_spec
from vinepaper.sim.layout import ACTION_LIMIT


def _activation(name: str):
    import torch

    try:
        return {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[name]
    except KeyError:
        raise ValueError(f"unknown activation {name!r}: use 'relu' or 'tanh'") from None


def check_hyper(algo: str, hyper: dict[str, Any]) -> None:
    """Reject hyperparameters ``algo`` does not have, or values of the wrong kind or range, before anything is
    built or written (the same checks :func:`make_agent` makes).

    :raises ConfigError: naming the key and, for an unknown one, the closest known name.
    """
    import inspect

    from vinepaper.config import ConfigError, did_you_mean, from_dict

    spec = agent_spec(algo)
    if not isinstance(hyper, dict) or not all(isinstance(k, str) for k in hyper):
        raise ConfigError(f"hyperparameters of {algo} must be a dict with names as keys, got {hyper!r}")
    if spec.networks is not None:
        from_dict(OffPolicyConfig, {**spec.defaults, **hyper})  # unknown keys, kinds and ranges
        _check_buffer_fits(algo, hyper)
        return
    hyper = dict(hyper)
    if "activation" in hyper:
        _activation(hyper.pop("activation"))
    known = {name for klass in spec.load_class().__mro__ if "__init__" in vars(klass)
             for name, p in inspect.signature(klass.__init__).parameters.items()
             if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)} - {"self", "policy", "env"}
    known |= {"horizon"} | ({"bound"} if spec.path == "residual" else set())
    for key in hyper:
        if key not in known:
            raise ConfigError(f"{algo} has no hyperparameter {key!r}.{did_you_mean(key, sorted(known))}")
    try:
        _check_sb3_hyper(algo, hyper)
    except (TypeError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
    _check_buffer_fits(algo, hyper)


def _check_buffer_fits(algo: str, hyper: dict) -> None:
    """A replay buffer that cannot fit in this machine's memory is refused before anything is allocated."""
    from vinepaper import limits
    from vinepaper.config import ConfigError

    try:
        limits.check_at_most(f"{algo} buffer_size", hyper.get("buffer_size"), limits.max_buffer_size(),
                             f"transitions of about {limits.TRANSITION_BYTES:,} bytes in this machine's memory")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


#: the SB3 agents' hyperparameters vinepaper's profiles set, with their kinds and ranges (others go to SB3 as they are)
_SB3_CHECKS = {
    "horizon": (int, 2, None), "n_steps": (int, 2, None), "batch_size": (int, 1, None), "n_epochs": (int, 1, None),
    "buffer_size": (int, 1, None), "learning_starts": (int, 0, None), "train_freq": (int, 1, None),
    "gradient_steps": (int, 1, None), "gamma": (float, 0.0, 1.0), "gae_lambda": (float, 0.0, 1.0),
    "tau": (float, 0.0, 1.0), "learning_rate": (float, 0.0, None), "clip_range": (float, 0.0, None),
    "ent_coef": (float, 0.0, None), "vf_coef": (float, 0.0, None), "max_grad_norm": (float, 0.0, None),
    "bound": (float, 0.0, ACTION_LIMIT), "critic_warmup": (int, 0, None),
}


def _check_sb3_hyper(algo: str, hyper: dict) -> None:
    import numbers

    zero_ok = ("ent_coef", "vf_coef")
    for key, value in hyper.items():
        if key not in _SB3_CHECKS:
            continue
        kind, lo, hi = _SB3_CHECKS[key]
        if key == "ent_coef" and AGENTS[algo].cls.endswith("SAC") and isinstance(value, str) \
                and value.startswith("auto"):
            continue  # SAC's learned entropy coefficient
        if isinstance(value, bool) or not isinstance(value, numbers.Integral if kind is int else numbers.Real):
            raise ValueError(f"{algo} hyperparameter {key} must be {'a whole number' if kind is int else 'a number'}"
                             f", got {value!r}")
        if kind is int:
            ok, want = value >= lo, f">= {lo}"
        else:
            ok = (value > lo or (key in zero_ok and value == lo)) and (hi is None or value <= hi) \
                and math.isfinite(value)
            want = f"in ({lo}, {hi}]" if hi is not None else (f">= {lo}" if key in zero_ok else f"> {lo}")
        if not ok:
            raise ValueError(f"{algo} hyperparameter {key} must be {want}, got {value!r}")
