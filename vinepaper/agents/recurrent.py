"""Recurrent SAC and TD3 (the paper's agents) and their variants, on the shared learner of :mod:`.offpolicy`
(which says how recurrent state is handled in training and at acting time)."""

from __future__ import annotations

import math

import numpy as np
import torch

from vinepaper.agents.common import RecurrentState, _adam, _polyak, _windows, own_name
from vinepaper.agents.networks import SACActor, SACCritic, TD3Actor, TD3Critic
from vinepaper.agents.offpolicy import RecurrentOffPolicy
from vinepaper.sim.layout import ACTION_DIM as ACT_DIM

__all__ = ["RecurrentOffPolicy", "RecurrentSAC", "RecurrentSACNoMemory", "RecurrentState", "RecurrentTD3",
           "RecurrentTD3BC", "own_name"]


class RecurrentSAC(RecurrentOffPolicy):
    """Soft Actor-Critic with LSTM actor and twin LSTM critics and a learned entropy temperature (target -4)."""

    algo = "sac"
    memory = True  #: False: every LSTM restarts from zeros at each step (:class:`RecurrentSACNoMemory`)

    def _build(self) -> None:
        cfg, dev, m = self.config, self.device, self.memory
        self.actor = SACActor(scale=cfg.action_scale, memory=m).to(dev)
        self.critics = torch.nn.ModuleList([SACCritic(memory=m), SACCritic(memory=m)]).to(dev)
        self.critics_target = torch.nn.ModuleList([SACCritic(memory=m), SACCritic(memory=m)]).to(dev)
        self.critics_target.load_state_dict(self.critics.state_dict())
        self.critics_target.requires_grad_(False)
        self.log_alpha = torch.tensor([math.log(cfg.init_alpha)], device=dev, requires_grad=True)
        self.actor_opt = _adam(self.actor.parameters(), cfg.learning_rate)
        self.critic_opt = _adam(self.critics.parameters(), cfg.learning_rate)
        self.alpha_opt = _adam([self.log_alpha], cfg.learning_rate)

    def _modules(self):
        return {"actor": self.actor, "critics": self.critics, "critics_target": self.critics_target}

    def _optimizers(self):
        return {"actor": self.actor_opt, "critic": self.critic_opt, "alpha": self.alpha_opt}

    def _extra_data(self):
        return {"log_alpha": float(self.log_alpha.item())}

    def _load_extra(self, data):
        with torch.no_grad():
            self.log_alpha.fill_(data["log_alpha"])

    def _squash(self, mean, std, deterministic=False, eps=None):
        """Squashed Gaussian: ``x ~ N(mu, sigma)``, ``a = s tanh(x / s)``; log-density of ``a / s`` in [-1, 1]^4.

        ``eps``: the standard normal draws to use (default: new ones, ``torch.randn_like(mean)``)."""
        s = self.config.action_scale
        x = mean if deterministic else mean + std * (torch.randn_like(mean) if eps is None else eps)
        u = torch.tanh(x / s)
        logp = torch.distributions.Normal(mean, std).log_prob(x).sum(-1)
        logp = logp + ACT_DIM * math.log(s) - torch.log(1 - u.pow(2) + 1e-6).sum(-1)
        return u * s, logp

    def _policy(self, obs, state, deterministic):
        mean, std, state = self.actor(obs[:, None], state)
        return self._squash(mean, std, deterministic)[0][:, 0], state

    def _update(self, b) -> dict[str, float]:
        cfg = self.config
        s = cfg.action_scale
        obs, act, L, obs_now, obs_next = self._sequences(b)
        alpha = self.log_alpha.exp().detach()
        # one pass of the actor over o_0 .. o_L serves both terms: its outputs at 1..L drive the target, those at
        # 0..L-1 the policy loss (the LSTM is causal and starts at zero, so they equal a pass over o_0 .. o_{L-1});
        # the critic step in between does not touch the actor. The target's draws are made for all L + 1 steps and
        # those at 1..L used, as a separate pass over o_0 .. o_L would: the random stream stays the one it was
        mean, std, _ = self.actor(obs)
        with torch.no_grad():
            eps = torch.randn_like(mean)[:, 1:]
            a_next, logp_next = self._squash(mean[:, 1:].detach(), std[:, 1:].detach(), eps=eps)
            q_next = torch.min(*(qt(obs_next, a_next / s)[0] for qt in self.critics_target))
            target = b.rewards + cfg.gamma * (1 - b.terminated) * (q_next - alpha * logp_next)
        critic_loss = self._critic_step(obs_now, act, target, b.mask)

        a_pi, logp = self._squash(mean[:, :L], std[:, :L])
        self.critics.requires_grad_(False)
        q_pi = torch.min(*(q(obs_now, a_pi / s)[0] for q in self.critics))
        self.critics.requires_grad_(True)
        actor_loss = self._masked_mean(alpha * logp - q_pi, b.mask)
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self._clip_grad_step(self.actor_opt, self.actor.parameters(), cfg.max_grad_norm)

        alpha_loss = -(self.log_alpha * self._masked_mean(logp.detach() + cfg.target_entropy, b.mask))
        self.alpha_opt.zero_grad()
        alpha_loss.backward()
        self.alpha_opt.step()
        _polyak(self.critics, self.critics_target, cfg.tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "alpha": alpha.item(),
                "entropy": -self._masked_mean(logp.detach(), b.mask).item()}


class RecurrentTD3(RecurrentOffPolicy):
    """TD3 with LSTM actor (tanh x20) and twin LSTM critics, policy delay 2 and target policy smoothing."""

    algo = "td3"

    def _build(self) -> None:
        cfg, dev = self.config, self.device
        self.actor = TD3Actor(scale=cfg.actor_scale).to(dev)
        self.actor_target = TD3Actor(scale=cfg.actor_scale).to(dev)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.actor_target.requires_grad_(False)
        self.critics = torch.nn.ModuleList([TD3Critic(), TD3Critic()]).to(dev)
        self.critics_target = torch.nn.ModuleList([TD3Critic(), TD3Critic()]).to(dev)
        self.critics_target.load_state_dict(self.critics.state_dict())
        self.critics_target.requires_grad_(False)
        self.actor_opt = _adam(self.actor.parameters(), cfg.learning_rate)
        self.critic_opt = _adam(self.critics.parameters(), cfg.learning_rate)

    def _modules(self):
        return {"actor": self.actor, "actor_target": self.actor_target, "critics": self.critics,
                "critics_target": self.critics_target}

    def _optimizers(self):
        return {"actor": self.actor_opt, "critic": self.critic_opt}

    @property
    def noise_std(self) -> float:
        """Current exploration noise [N m]: decays by ``noise_decay`` per control step of one robot to ``noise_min``.

        Each robot counts its own steps, as each of MATLAB's parallel workers decays its own copy of the noise
        model; counting all robots together would cut the noise to its floor 16x sooner (after 15 k of the
        quick profile's vector steps), long before the critic has learnt anything worth exploiting.
        """
        cfg = self.config
        n = self.env.num_envs if self.env is not None else 1
        steps = max(self.num_timesteps - cfg.learning_starts, 0) / n
        return max(cfg.noise_std * (1 - cfg.noise_decay) ** steps, cfg.noise_min)

    def _policy(self, obs, state, deterministic):
        a, state = self.actor(obs[:, None], state)
        return a[:, 0], state

    def _explore(self, obs, state, starts):
        action, state = self.predict(obs, state, starts, deterministic=True)
        return (action + self._noise(action.shape, starts)).astype(np.float32), state

    def _noise(self, shape, starts) -> np.ndarray:
        """Exploration noise [N m] of std :attr:`noise_std`: independent per step (the paper's), or with
        ``noise_type="ou"`` an Ornstein-Uhlenbeck process per robot and torque (restarted at 0 when an episode
        starts) whose stationary std is :attr:`noise_std` and whose correlation time is ``1 / ou_theta`` steps,
        so that a push lasts long enough to move a robot whose speed responds over seconds."""
        cfg = self.config
        sigma = self.noise_std
        if cfg.noise_type == "gaussian":
            return self.rng.normal(0.0, sigma, shape)
        if self._ou is None or self._ou.shape != shape:
            self._ou = np.zeros(shape)
        if starts is not None:
            self._ou[np.asarray(starts, dtype=bool)] = 0.0
        theta = cfg.ou_theta
        self._ou += -theta * self._ou + sigma * math.sqrt(2.0 * theta - theta * theta) * self.rng.normal(size=shape)
        return self._ou.copy()

    def _update(self, b) -> dict[str, float]:
        cfg = self.config
        s = cfg.action_scale
        obs, act, L, obs_now, obs_next = self._sequences(b)
        with torch.no_grad():
            a_next, _ = self.actor_target(obs)
            noise = (torch.randn_like(a_next) * cfg.target_noise).clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
            a_next = ((a_next[:, 1:] + noise[:, 1:]).clamp(-s, s) / s).contiguous()
            q_next = torch.min(*(qt(obs_next, a_next)[0] for qt in self.critics_target))
            target = b.rewards + cfg.gamma * (1 - b.terminated) * q_next
        critic_loss = self._critic_step(obs_now, act, target, b.mask)
        stats = {"critic_loss": critic_loss.item()}
        if self._n_updates % cfg.policy_delay == 0:
            a_pi, _ = self.actor(obs_now)
            self.critics.requires_grad_(False)
            # the actor's raw output (up to +-20 N m) goes to the critic unclipped, as in the authors' TD3: clipping
            # here would zero the gradient wherever the x20 tanh saturates past the +-10 N m the env applies
            q_pi = self.critics[0](obs_now, a_pi / s)[0]
            actor_loss = -self._masked_mean(q_pi, b.mask)
            if cfg.bc_weight > 0:  # TD3+BC on the warm-up's demonstrations (while the ring still holds them)
                n_demo = cfg.learning_starts // self.buffer.n_envs  # a robot's first slots hold the warm-up
                scale = self._masked_mean(q_pi.abs(), b.mask).detach().clamp(min=1e-6)
                if cfg.bc_batch and not self.buffer.full:  # a mini-batch of demonstrations of its own
                    d = self.buffer.sample(cfg.bc_batch, self.rng, first=n_demo)
                    a_d, _ = self.actor(_windows(d.observations, L)[0])
                    bc = self._masked_mean((((a_d - d.actions) / s) ** 2).sum(-1), d.mask)
                else:
                    demo = b.mask * (b.slots < n_demo).float() * (0.0 if self.buffer.full else 1.0)
                    bc = self._masked_mean((((a_pi - b.actions) / s) ** 2).sum(-1), demo)
                actor_loss = actor_loss / scale + cfg.bc_weight * bc
                stats["bc_loss"] = bc.item()
            if cfg.action_penalty > 0:  # keep the actor's output inside the clip, where its noise is not cut off
                excess = torch.relu(a_pi.abs() - s) / s
                actor_loss = actor_loss + cfg.action_penalty * self._masked_mean((excess ** 2).sum(-1), b.mask)
            self.critics.requires_grad_(True)
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self._clip_grad_step(self.actor_opt, self.actor.parameters(), cfg.max_grad_norm)
            _polyak(self.actor, self.actor_target, cfg.tau)
            stats["actor_loss"] = actor_loss.item()
        _polyak(self.critics, self.critics_target, cfg.tau)
        stats["noise_std"] = self.noise_std
        return stats


class RecurrentSACNoMemory(RecurrentSAC):
    """The memory ablation (``sac_nomem``, docs/model.md#memory-ablation): recurrent SAC exactly (networks,
    parameters, sequence buffer, windows, hyperparameters, budget) with every LSTM of the actor and the critics
    started from a zero state at each step, so nothing carries from one step to the next."""

    algo = "sac_nomem"
    memory = False


class RecurrentTD3BC(RecurrentTD3):
    """The labelled TD3 variant (``td3_bc``): the paper's recurrent TD3 (networks, MDP, noise, x20 actor) with the
    tracker's demonstrations in the warm-up and TD3+BC's imitation term; its defaults are in
    :data:`vinepaper.agents.registry.AGENTS` (``td3_bc``)."""

    algo = "td3_bc"
