"""Simple scripted policies over the observation (no learning): references and notebook examples."""

from __future__ import annotations

import numpy as np

from vinepaper.sim.layout import ACTION_DIM, ACTION_LIMIT


def random_policy(rng: np.random.Generator, limit: float = ACTION_LIMIT):
    """A policy drawing torques uniformly in ``[-limit, limit]^4``."""

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        return rng.uniform(-limit, limit, (len(obs), ACTION_DIM))

    return act


def heading_controller(obs: np.ndarray, *, k_turn: float = 6.0, forward: float = 2.0,
                       v_target: float = 1.5, k_speed: float = 4.0, k_omega: float = 0.0) -> np.ndarray:
    """Turn toward the goal and drive forward, slower when facing away: a proportional controller.

    Reads only the observation: the heading error ``e`` from ``(sin e, cos e)`` (indices 2, 3) and ``v / 5``
    (index 5), and with ``k_omega > 0`` the yaw rate ``omega / 5`` (index 6) to damp the turn. It is blind to
    the map, so it drives straight through obstacles; it shows what the learned agents must improve on.

    :param obs: ``(..., 407)`` observations.
    :return: ``(..., 4)`` torques ``[FL, FR, RL, RR]`` in N m.
    """
    obs = np.asarray(obs, dtype=np.float64)
    e = np.arctan2(obs[..., 2], obs[..., 3])
    v = obs[..., 5] * 5.0
    push = np.clip(forward + k_speed * (v_target * np.cos(e).clip(0, 1) - v), -ACTION_LIMIT, ACTION_LIMIT)
    turn = np.clip(k_turn * e - k_omega * obs[..., 6] * 5.0, -ACTION_LIMIT, ACTION_LIMIT)
    left, right = push - turn, push + turn
    return np.stack([left, right, left, right], axis=-1)


class ScriptedAgent:
    """A function ``obs -> torques`` behind the agents' ``predict(obs, state, episode_start, deterministic)``,
    so scripted controllers go through the same evaluation as trained agents. Counts the recurrent resets it
    was asked for (``resets``)."""

    def __init__(self, act=None) -> None:
        if act is None:  # a damped heading controller that turns cleanly at waypoints
            def act(obs):
                return heading_controller(obs, v_target=1.0, k_omega=1.5)

        self.act = act
        self.resets = 0

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if episode_start is not None:
            self.resets += int(np.sum(episode_start))
        obs = np.atleast_2d(observation)
        return np.asarray(self.act(obs), dtype=np.float64).reshape(len(obs), ACTION_DIM), state
