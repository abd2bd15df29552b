"""Running policies in the environments and recording what happened."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import mdp
from .env import VineyardNavEnv, VineyardVecEnv


@dataclass(frozen=True)
class Episode:
    """One recorded episode.

    :param states: ``(T + 1, 7)`` robot states, the initial one first.
    :param actions: ``(T, 4)`` torques as commanded (before clipping).
    :param rewards: ``(T,)``.
    :param terms: each reward term (and ``t_diff``, ``v_safe``, ``distance``) as ``(T,)``.
    :param end_reason: one of :data:`vinepaper.mdp.REASONS`.
    :param segment: the segment's name.
    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terms: dict
    end_reason: str
    segment: str
    goal: np.ndarray

    @property
    def ret(self) -> float:
        return float(self.rewards.sum())

    def __len__(self) -> int:
        return len(self.rewards)


def run_episode(env: VineyardNavEnv, policy: Callable[[np.ndarray], np.ndarray], *, seed: int | None = None,
                options: dict | None = None) -> Episode:
    """Roll ``policy(obs) -> torques`` for one episode of ``env``, recording states, actions and reward terms."""
    obs, info = env.reset(seed=seed, options=options)
    states = [env.state.robot[0].copy()]
    actions, rewards = [], []
    terms = {k: [] for k in (*mdp.REWARD_TERMS, "t_diff", "v_safe", "distance")}
    while True:
        a = np.asarray(policy(obs), dtype=np.float64).reshape(4)
        obs, r, term, trunc, step_info = env.step(a)
        states.append(env.state.robot[0].copy())
        actions.append(a)
        rewards.append(r)
        for k in mdp.REWARD_TERMS:
            terms[k].append(step_info["rewards"][k])
        for k in ("t_diff", "v_safe", "distance"):
            terms[k].append(step_info[k])
        if term or trunc:
            break
    return Episode(np.array(states), np.array(actions), np.array(rewards),
                   {k: np.array(v) for k, v in terms.items()}, step_info["end_reason"], info["segment"],
                   info["goal"])


def batch_episodes(vec: VineyardVecEnv, policy: Callable[[np.ndarray], np.ndarray], n_episodes: int,
                   max_steps: int = 10**6) -> dict:
    """Run ``policy`` on every robot of ``vec`` until ``n_episodes`` episodes have ended.

    :return: ``{"returns": (n,), "lengths": (n,), "reasons": [str], "counts": Counter}``.
    """
    obs = vec.reset()
    ret = np.zeros(vec.num_envs)
    length = np.zeros(vec.num_envs, dtype=np.int64)
    returns, lengths, reasons = [], [], []
    for _ in range(max_steps):
        obs, r, done, infos = vec.step(policy(obs))
        ret += r
        length += 1
        for i in np.flatnonzero(done):
            returns.append(ret[i])
            lengths.append(length[i])
            reasons.append(infos[i]["end_reason"])
            ret[i], length[i] = 0.0, 0
        if len(returns) >= n_episodes:
            break
    return {"returns": np.array(returns[:n_episodes]), "lengths": np.array(lengths[:n_episodes]),
            "reasons": reasons[:n_episodes], "counts": Counter(reasons[:n_episodes])}
