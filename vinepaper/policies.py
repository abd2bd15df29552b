"""Simple scripted policies over the observation (no learning): references and notebook examples."""

from __future__ import annotations

import numpy as np


def random_policy(rng: np.random.Generator, limit: float = 10.0):
    """A policy drawing torques uniformly in ``[-limit, limit]^4``."""

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        return rng.uniform(-limit, limit, (len(obs), 4))

    return act


def heading_controller(obs: np.ndarray, *, k_turn: float = 6.0, forward: float = 2.0,
                       v_target: float = 1.5, k_speed: float = 4.0) -> np.ndarray:
    """Turn toward the goal and drive forward, slower when facing away: a proportional controller.

    Reads only the observation: the heading error ``e`` from ``(sin e, cos e)`` (indices 2, 3) and ``v / 5``
    (index 5). It is blind to the map, so it drives straight through obstacles; it shows what the learned
    agents must improve on.

    :param obs: ``(..., 407)`` observations.
    :return: ``(..., 4)`` torques ``[FL, FR, RL, RR]`` in N m.
    """
    obs = np.asarray(obs, dtype=np.float64)
    e = np.arctan2(obs[..., 2], obs[..., 3])
    v = obs[..., 5] * 5.0
    push = np.clip(forward + k_speed * (v_target * np.cos(e).clip(0, 1) - v), -10, 10)
    turn = np.clip(k_turn * e, -10, 10)
    left, right = push - turn, push + turn
    return np.stack([left, right, left, right], axis=-1)
