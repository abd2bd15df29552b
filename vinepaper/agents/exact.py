"""Float64 inference for Stable-Baselines3 policies: the evaluation's half of bit-reproducible rollouts.

A closed-loop rollout is chaotic: a last-bit difference in one torque can change a 300-step route by tens of
steps. float32 matmuls and LSTMs round differently on different CPUs (oneDNN and OpenBLAS pick kernels by
instruction set: AVX2, AVX-512, AMX), with different thread counts and with different batch sizes, by about
1e-6 of the action, so a committed evaluation made on one machine did not re-derive on another. Evaluation
therefore (``docs/model.md#exact-evaluation``):

1. runs the policy in float64 (this module for SB3's policies; vinepaper's recurrent SAC/TD3 follow their actor's
   dtype), which leaves differences of about 1e-15 N m between machines, and
2. rounds every torque to :data:`vinepaper.sim.mdp.TORQUE_QUANTUM` (2^-20 N m, :func:`vinepaper.sim.mdp.
   protocol_action`), which absorbs them: a rounding boundary falls between two machines' values with
   probability about 1e-9 per torque.

The observation is float32 (the MDP's), which absorbs the dynamics' own last-bit differences the same way.

:class:`Float64Policy` wraps an SB3 ``BasePolicy`` (PPO's ``ActorCriticPolicy``, SAC's and TD3's policies,
sb3-contrib's ``RecurrentActorCriticPolicy``) converted to float64, with SB3's ``predict`` signature and
post-processing (unscale a squashed action, else clip to the action space). SB3's own ``predict`` cannot run a
float64 network: its observation preprocessing casts to float32, and RecurrentPPO builds its LSTM state in
float32.
"""

from __future__ import annotations

import contextlib

import numpy as np
import torch


@contextlib.contextmanager
def _float64_preprocessing():
    """SB3's ``BaseModel.extract_features`` with the observation kept in float64 (SB3 casts Box observations to
    float32 in ``preprocess_obs``; vinepaper's observations are a flat Box, nothing else to preprocess)."""
    from stable_baselines3.common import policies

    original = policies.preprocess_obs

    def keep_float64(obs, observation_space, normalize_images=True):
        return obs.to(torch.float64)

    policies.preprocess_obs = keep_float64
    try:
        yield
    finally:
        policies.preprocess_obs = original


class Float64Policy:
    """An SB3 policy evaluated in float64: ``predict(obs, state, episode_start, deterministic) -> (action,
    state)`` as SB3's, recurrent state included for RecurrentPPO (``(h, c)`` numpy arrays, as sb3-contrib's).

    :param policy: the SB3 policy; it is converted to float64 in place.
    """

    def __init__(self, policy):
        self.policy = policy.to(torch.float64)
        self.policy.set_training_mode(False)
        self.recurrent = hasattr(policy, "lstm_actor")

    def __getattr__(self, name):  # observation_space, action_space, device, ... of the wrapped policy
        return getattr(self.__dict__["policy"], name)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        p = self.policy
        shape = p.observation_space.shape
        arr = np.asarray(observation)
        single = arr.ndim == len(shape)
        obs = torch.as_tensor(arr.reshape(-1, *shape), dtype=torch.float64, device=p.device)
        n = obs.shape[0]
        new_state = None
        with torch.no_grad(), _float64_preprocessing():
            if self.recurrent:
                lstm = p.lstm_actor
                if state is None:
                    state = (np.zeros((lstm.num_layers, n, lstm.hidden_size)),) * 2
                starts = np.zeros(n) if episode_start is None else np.asarray(episode_start, dtype=np.float64)
                h, c = (torch.as_tensor(np.asarray(s), dtype=torch.float64, device=p.device) for s in state)
                actions, (h, c) = p._predict(obs, lstm_states=(h, c),
                                             episode_starts=torch.as_tensor(starts, device=p.device),
                                             deterministic=deterministic)
                new_state = (h.cpu().numpy(), c.cpu().numpy())
            else:
                actions = p._predict(obs, deterministic=deterministic)
        actions = actions.cpu().numpy().reshape(-1, *p.action_space.shape)
        if p.squash_output:
            actions = p.unscale_action(actions)
        else:
            actions = np.clip(actions, p.action_space.low, p.action_space.high)
        return (actions[0] if single else actions), new_state
