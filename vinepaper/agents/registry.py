"""One way to make, load and size every agent, by name.

| name | algorithm | memory |
|---|---|---|
| ``ppo`` | Stable-Baselines3 PPO, actor 407-256-256-4, critic 407-256-256-1 (the paper's) | none |
| ``sac`` | :class:`~vinepaper.agents.recurrent.RecurrentSAC` (the paper's) | LSTM |
| ``td3`` | :class:`~vinepaper.agents.recurrent.RecurrentTD3` (the paper's) | LSTM |
| ``sac_ff`` | Stable-Baselines3 SAC, 256-256 MLPs (ablation) | none |
| ``td3_ff`` | Stable-Baselines3 TD3, 256-256 MLPs (ablation) | none |
| ``recurrent_ppo`` | sb3-contrib RecurrentPPO, LSTM 128 (ablation) | LSTM |

Every agent has ``learn(total_timesteps, callback=..., progress_bar=...)``,
``predict(obs, state=None, episode_start=None, deterministic=False) -> (action, state)``, ``save(path)`` and
``Class.load(path, env=...)``.
"""

from __future__ import annotations

from typing import Any

import torch

from .networks import SACActor, SACCritic, TD3Actor, TD3Critic, count
from .recurrent import OffPolicyConfig, RecurrentSAC, RecurrentTD3

ALGOS = ("ppo", "sac", "td3", "sac_ff", "td3_ff", "recurrent_ppo")
RECURRENT = {"sac", "td3", "recurrent_ppo"}


def check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}: use one of {', '.join(ALGOS)}")
    return algo


def agent_class(algo: str):
    """The class whose ``load`` restores a saved agent of ``algo``."""
    check_algo(algo)
    if algo == "sac":
        return RecurrentSAC
    if algo == "td3":
        return RecurrentTD3
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac_ff": SAC, "td3_ff": TD3}[algo]


def _activation(name: str):
    try:
        return {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[name]
    except KeyError:
        raise ValueError(f"unknown activation {name!r}: use 'relu' or 'tanh'") from None


def make_agent(algo: str, env, hyper: dict[str, Any] | None = None, *, seed: int = 0, device: str = "auto",
               tensorboard_log: str | None = None):
    """A new agent of ``algo`` on ``env`` (an SB3 VecEnv) with ``hyper`` overriding the paper's settings.

    Unknown hyperparameter names are rejected (by the dataclass config or by SB3's constructor).
    """
    check_algo(algo)
    hyper = dict(hyper or {})
    if algo in ("sac", "td3"):
        from ..config import from_dict

        cls = RecurrentSAC if algo == "sac" else RecurrentTD3
        return cls(env, from_dict(OffPolicyConfig, hyper), seed=seed, device=device, tensorboard_log=tensorboard_log)
    act = _activation(hyper.pop("activation", "relu"))
    common = {"seed": seed, "device": device, "tensorboard_log": tensorboard_log, "verbose": 0}
    if algo in ("ppo", "recurrent_ppo"):
        # the paper's PPO settings; the horizon (3000 transitions) is split over the robots
        horizon = hyper.pop("horizon", 3000)
        kw = {"n_steps": max(horizon // env.num_envs, 2), "batch_size": 512, "n_epochs": 10, "learning_rate": 3e-4,
              "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.01, "max_grad_norm": 1.0, **hyper}
        if algo == "ppo":
            from stable_baselines3 import PPO

            return PPO("MlpPolicy", env, policy_kwargs={"net_arch": {"pi": [256, 256], "vf": [256, 256]},
                                                       "activation_fn": act}, **kw, **common)
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO("MlpLstmPolicy", env, policy_kwargs={"net_arch": {"pi": [256], "vf": [256]},
                                                                "lstm_hidden_size": 128, "activation_fn": act},
                            **kw, **common)
    from stable_baselines3 import SAC, TD3

    kw = {"learning_rate": 3e-4, "gamma": 0.99, "tau": 0.005, "batch_size": 256, "buffer_size": 1_000_000,
          "learning_starts": 5000, **hyper}
    cls = SAC if algo == "sac_ff" else TD3
    return cls("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256], "activation_fn": act}, **kw, **common)


def load_agent(algo: str, path, env=None, device: str = "auto"):
    """Load a saved agent of ``algo`` (weights and settings; attach ``env`` to keep training)."""
    return agent_class(algo).load(path, env=env, device=device)


def save_policy(model, path) -> None:
    """Save only the weights acting needs (no optimiser state, replay buffer or target networks).

    Recurrent SAC/TD3 keep their actor; the SB3 agents their ``policy`` (for PPO actor and critic, 0.34 M) with
    its constructor arguments (SB3's own ``policy.save`` forgets RecurrentPPO's LSTM size).
    """
    if hasattr(model, "save_policy"):
        model.save_policy(path)
        return
    from stable_baselines3.common.save_util import save_to_zip_file

    policy = model.policy
    data = policy._get_constructor_parameters()
    if hasattr(policy, "lstm_actor"):
        data["lstm_hidden_size"] = policy.lstm_actor.hidden_size
        data["n_lstm_layers"] = policy.lstm_actor.num_layers
    save_to_zip_file(path, data={"policy_data": data, "weights_only": True}, params={"policy": policy.state_dict()})


def load_policy(algo: str, path, device: str = "auto"):
    """What :func:`save_policy` wrote, as an object with ``predict(obs, state, episode_start, deterministic)``."""
    cls = agent_class(algo)
    if algo in ("sac", "td3"):
        return cls.load(path, device=device)
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.common.utils import get_device

    data, params, _ = load_from_zip_file(path, device=device)
    if not data or "policy_data" not in data:
        raise ValueError(f"{path} is not a policy written by vinepaper.agents.save_policy (algo {algo!r})")
    policy_cls = cls.policy_aliases["MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy"]
    policy = policy_cls(**data["policy_data"])
    try:
        policy.load_state_dict(params["policy"])
    except RuntimeError as exc:
        raise ValueError(f"{path} does not hold a {algo} policy: {str(exc).splitlines()[0]}") from None
    policy.to(get_device(device))
    policy.set_training_mode(False)
    return policy


def parameter_count(algo: str) -> int:
    """Trainable parameters of the agent as the paper counts them: actor plus critics, without target copies
    (and without SAC's entropy temperature). ``sac`` 0.96 M, ``td3`` 1.11 M, ``ppo`` 0.34 M."""
    check_algo(algo)
    if algo == "sac":
        return count(SACActor()) + 2 * count(SACCritic())
    if algo == "td3":
        return count(TD3Actor()) + 2 * count(TD3Critic())
    from ..env import action_space, observation_space
    from ..mdp import MDPParams

    obs_space, act_space = observation_space(), action_space(MDPParams())
    if algo == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = ActorCriticPolicy(obs_space, act_space, lambda _: 3e-4,
                                   net_arch={"pi": [256, 256], "vf": [256, 256]}, activation_fn=torch.nn.ReLU)
        return count(policy)
    if algo == "recurrent_ppo":
        from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

        policy = RecurrentActorCriticPolicy(obs_space, act_space, lambda _: 3e-4, net_arch={"pi": [256], "vf": [256]},
                                            lstm_hidden_size=128)
        return count(policy)
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    cls = SACPolicy if algo == "sac_ff" else TD3Policy
    policy = cls(obs_space, act_space, lambda _: 3e-4, net_arch=[256, 256])
    return count(policy.actor) + count(policy.critic)
