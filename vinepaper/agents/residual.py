"""SB3's SAC as a residual learner on the pure-pursuit tracker (``docs/model.md#path-conditioned``), for the
path-conditioned environment (:class:`vinepaper.agents.pathfollow.PathFollowEnv`, mode ``"residual"``).

What makes it a residual learner, against the two failures the field reports (a critic that knows nothing of the
base controller; a residual that moves before it is understood):

* **step 0 is the tracker**: the actor's mean layer starts at zero (weights and bias), so the greedy residual is
  exactly 0 and the robot drives as the tracker until learning moves it; its log-std starts at ``init_log_std``
  (default -1: exploration of about a third of the bound, not SAC's usual whole range);
* **the replay buffer starts with the tracker's own transitions**: for the first ``learning_starts`` steps the
  residual is 0, not SAC's uniform random actions;
* **the critic warms up first**: for the first ``critic_warmup`` gradient steps the actor's learning rate is 0 (its
  optimiser still runs, so nothing else about the update changes), and only the critics learn the tracker's value.

Feed-forward (SB3's ``MlpPolicy``): there is no recurrent state to get wrong, and the observation carries the path.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3 import SAC


class PathSAC(SAC):
    """SB3's SAC as the path-conditioned agent without the residual (``sac_path``: the torques from the
    observation alone); its own class so that its files name it."""

    algo = "sac_path"


class ResidualSAC(SAC):
    """SAC with a zero-initialised residual, tracker warm-up transitions and a critic-first warm-up (module
    docstring). Every SB3 SAC keyword is accepted; ``critic_warmup`` [gradient steps] and ``init_log_std`` are its
    own."""

    algo = "sac_residual"

    def __init__(self, policy, env, *, critic_warmup: int = 1000, init_log_std: float = -1.0, **kwargs):
        if critic_warmup < 0:
            raise ValueError(f"critic_warmup must be >= 0 gradient steps, got {critic_warmup!r}")
        if kwargs.get("use_sde"):
            raise ValueError("ResidualSAC explores with its Gaussian residual; use_sde is not supported")
        self.critic_warmup = int(critic_warmup)
        self.init_log_std = float(init_log_std)
        super().__init__(policy, env, **kwargs)

    def _setup_model(self) -> None:
        import torch as th

        super()._setup_model()
        with th.no_grad():
            self.actor.mu.weight.zero_()
            self.actor.mu.bias.zero_()
            self.actor.log_std.weight.zero_()
            self.actor.log_std.bias.fill_(self.init_log_std)

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        if self.num_timesteps < learning_starts:  # the tracker's own transitions: the residual is 0
            a = np.zeros((n_envs, *self.action_space.shape), dtype=np.float32)
            return a, self.policy.scale_action(a)
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self._n_updates < self.critic_warmup:  # the critics learn the tracker's value before the actor moves
            for group in self.actor.optimizer.param_groups:
                group["lr"] = 0.0
