"""Recurrent SAC and TD3, built on Stable-Baselines3's building blocks.

SB3 has no recurrent off-policy algorithm (sb3-contrib's request for a recurrent SAC is open), so these two
classes add one in SB3's style: they step an SB3 ``VecEnv``, log through SB3's logger, run SB3 callbacks and
update targets as SB3's ``polyak_update`` does (saves are vinepaper's data-only files). Only the parts that
recurrence changes are new: the :class:`~vinepaper.agents.buffers.SequenceReplayBuffer`, the LSTM networks, and
the losses over masked sequences.

Recurrent state in training: every sampled window of ``seq_len`` steps starts from a **zero state**. Stored
states would go stale as the networks change (Kapturowski et al., R2D2), and a burn-in prefix costs extra
forward passes per update; with a 10-step window and an observation that already holds the local map and the
goal direction, the memory the agents need is short, and zero starts keep the update exact for what it sees.
At acting time the state is carried across steps and reset at episode starts, as sb3-contrib's RecurrentPPO
does; :meth:`predict` takes and returns it.
"""

from __future__ import annotations

import functools
import math
import time
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.utils import get_device, set_random_seed

from vinepaper.agents.buffers import SequenceReplayBuffer
from vinepaper.agents.networks import SACActor, SACCritic, TD3Actor, TD3Critic
from vinepaper.agents.registry import OffPolicyConfig
from vinepaper.sim.layout import ACTION_DIM as ACT_DIM


class RecurrentState(NamedTuple):
    """The actor's memory between calls of :meth:`RecurrentOffPolicy.predict` (as sb3-contrib's ``RNNStates``).

    :param lstm: one ``(h, c)`` pair per LSTM layer of the actor, each ``(1, n_robots, hidden)``.
    """

    lstm: tuple


@functools.lru_cache(maxsize=1)
def _warn_if_bf16_emulated() -> None:
    """Once per process: bf16 updates on a CPU without native bfloat16 (AVX-512 BF16 or AMX) still train, but
    slower than float32 (docs/training.md, "Faster updates", per CPU kind)."""
    from vinepaper.provenance import cpu

    isa = cpu()["isa"]
    if isa not in ("AMX", "AVX-512 BF16"):
        warnings.warn(f"precision='bf16' on a CPU without native bfloat16 ({isa}): the updates are emulated and run "
                      "slower than with precision='fp32' here (docs/training.md: measured figures per CPU kind)",
                      RuntimeWarning, stacklevel=3)


def _zero_where(state, starts: torch.Tensor):
    """Zero the recurrent state of the robots that start an episode (``starts`` ``(n,)`` bool)."""
    if state is None:
        return None
    keep = (~starts).float().view(1, -1, 1)
    return tuple(_zero_tuple(s, keep) for s in state)


def _layers(state):
    """The per-layer states inside ``state`` (a :class:`RecurrentState`, or None for zeros)."""
    if state is None or isinstance(state, RecurrentState):
        return None if state is None else state.lstm
    raise TypeError(f"state must be the RecurrentState that predict returned, or None; got {type(state).__name__}")


def _zero_tuple(s, keep):
    if s is None:
        return None
    if isinstance(s, tuple) and len(s) == 2 and isinstance(s[0], torch.Tensor):
        return (s[0] * keep, s[1] * keep)
    return tuple(_zero_tuple(x, keep) for x in s)


def _windows(obs: torch.Tensor, L: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``o_0 .. o_{L-1}`` and ``o_1 .. o_L`` of ``obs (B, L + 1, d)`` as contiguous tensors: a linear layer whose
    weights take no gradient (target networks, the critics inside the actor loss) runs a strided input as a
    batched product with its weight expanded per sequence, 1.7x slower than one matrix product."""
    return obs[:, :L].contiguous(), obs[:, 1:].contiguous()


def _adam(params, lr: float) -> torch.optim.Adam:
    """Adam as SB3 makes it, in one fused kernel per step (``fused=True``, on the CPU too since torch 2.4) instead
    of a Python loop of small kernels per weight tensor."""
    return torch.optim.Adam(params, lr=lr, fused=True)


@torch.no_grad()
def _polyak(net: torch.nn.Module, target: torch.nn.Module, tau: float) -> None:
    """SB3's ``polyak_update`` (``target <- (1 - tau) target + tau net``, the same two operations per tensor) as two
    calls over all tensors at once."""
    t = list(target.parameters())
    torch._foreach_mul_(t, 1.0 - tau)
    torch._foreach_add_(t, list(net.parameters()), alpha=tau)


def _wrap_env(env):
    """``env`` as the VecEnv the learning loop steps: a VecEnv as it is; a gymnasium env (or an env id, made with
    ``gymnasium.make``) in a ``Monitor`` and a one-env ``DummyVecEnv``, as SB3's algorithms wrap one."""
    if env is None:
        return None
    from stable_baselines3.common.vec_env import VecEnv

    if isinstance(env, VecEnv):
        return env
    import gymnasium as gym

    if isinstance(env, str):
        env = gym.make(env)
    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium env, an env id or an SB3 VecEnv, got {type(env).__name__}")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: Monitor(env)])


def own_name(path) -> Path:
    """The name a vinepaper agent file gets for ``path``: ``.safetensors`` in place of SB3's ``.zip``, or appended
    when the name has no suffix (as SB3 appends ``.zip``)."""
    path = Path(path)
    if path.suffix == ".zip":
        return path.with_suffix(".safetensors")
    return path if path.suffix else path.with_name(path.name + ".safetensors")


class RecurrentOffPolicy:
    """What recurrent SAC and TD3 share: acting with state, the sequence buffer, the learning loop, save/load.

    :param env: an SB3 ``VecEnv`` (e.g. :class:`vinepaper.agents.vecenv.VineyardVecEnv`), or None to load for inference.
    :param config: :class:`OffPolicyConfig`.
    :param seed: seeds python, numpy and torch (and the env).
    :param device: ``"auto"`` (CUDA when present), ``"cpu"`` or ``"cuda"``.
    """

    algo = "base"

    def __init__(self, env=None, config: OffPolicyConfig | None = None, *, seed: int = 0, device: str = "auto",
                 tensorboard_log: str | None = None, **hyperparameters: Any) -> None:
        """``config`` holds the hyperparameters; as with SB3's algorithms they may also be given as keywords
        (``RecurrentSAC(env, learning_starts=10)``), over ``config``'s (an unknown one is refused, with the
        nearest name)."""
        from dataclasses import asdict

        from vinepaper.config import from_dict

        config = config or OffPolicyConfig()
        if hyperparameters:
            config = from_dict(OffPolicyConfig, {**asdict(config), **hyperparameters})
        self.config = config
        self.seed = seed
        self.device = get_device(device)
        if self.config.precision == "bf16" and self.device.type == "cpu":
            _warn_if_bf16_emulated()
        self.env = _wrap_env(env)
        self.num_timesteps = 0
        self._n_updates = 0
        self.tensorboard_log = tensorboard_log
        set_random_seed(seed)
        self.rng = np.random.default_rng(seed)
        self._build()
        self.buffer: SequenceReplayBuffer | None = None
        self._logger: Logger | None = None
        self._last_obs = None
        self._state = None
        self._starts = None
        self._ou: np.ndarray | None = None  # the OU exploration noise's state (noise_type="ou")
        #: who acts in the warm-up when ``config.warmup == "tracker"`` (``act(env, starts) -> torques``)
        self.warmup_policy = None

    # ------------------------------------------------------------------------------------- SB3-like API
    @property
    def logger(self) -> Logger:
        if self._logger is None:
            self._logger = configure(None, [])
        return self._logger

    def set_logger(self, logger: Logger) -> None:
        self._logger = logger

    def get_env(self):
        return self.env

    def set_env(self, env) -> None:
        """Train on ``env`` from now on (a VecEnv, a gymnasium env or an env id, wrapped as SB3 does)."""
        self.env = _wrap_env(env)
        self._last_obs = None

    @property
    def n_envs(self) -> int:
        return self.env.num_envs

    def get_vec_normalize_env(self):
        """The ``VecNormalize`` wrapper of the training env, if any (SB3's ``EvalCallback`` asks)."""
        from stable_baselines3.common.vec_env import unwrap_vec_normalize

        return None if self.env is None else unwrap_vec_normalize(self.env)

    # -------------------------------------------------------------------------------------- to override
    def _build(self) -> None:
        raise NotImplementedError

    def _policy(self, obs: torch.Tensor, state, deterministic: bool):
        """``(action (n, 4) torques, new_state)`` for one step of ``obs (n, 407)``."""
        raise NotImplementedError

    def _update(self, batch) -> dict[str, float]:
        raise NotImplementedError

    def _modules(self) -> dict[str, torch.nn.Module]:
        raise NotImplementedError

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        raise NotImplementedError

    # --------------------------------------------------------------------------------------------- acting
    def predict(self, observation: np.ndarray, state=None, episode_start: np.ndarray | None = None,
                deterministic: bool = False):
        """Actions for ``observation`` ``(n, 407)`` or ``(407,)``, carrying the LSTM state like RecurrentPPO.

        :param state: the :class:`RecurrentState` returned by the previous call, or None (zeros).
        :param episode_start: ``(n,)`` bool, True where an episode starts (its state is reset).
        :return: ``(actions (n, 4) or (4,), RecurrentState)``.
        """
        single = np.asarray(observation).ndim == 1
        dtype = next(self.actor.parameters()).dtype  # float64 where the policy was loaded for evaluation
        obs = torch.as_tensor(np.atleast_2d(observation), dtype=dtype, device=self.device)
        layers = _layers(state)
        if episode_start is not None:
            layers = _zero_where(layers, torch.as_tensor(np.atleast_1d(episode_start), device=self.device).bool())
        with torch.no_grad():
            action, layers = self._policy(obs, layers, deterministic)
        action = action.cpu().numpy()
        return (action[0] if single else action), RecurrentState(layers)

    # -------------------------------------------------------------------------------------------- learning
    def learn(self, total_timesteps: int, callback: BaseCallback | list | None = None,
              reset_num_timesteps: bool = False, progress_bar: bool = False):
        """Collect ``total_timesteps`` environment steps (all robots together), updating as configured."""
        if self.env is None:
            raise ValueError("no environment: pass env= or call set_env() before learn()")
        cfg = self.config
        n = self.env.num_envs
        self._ensure_buffer()
        if isinstance(callback, list):
            callback = CallbackList(callback)
        elif callable(callback) and not isinstance(callback, BaseCallback):
            from stable_baselines3.common.callbacks import ConvertCallback

            callback = ConvertCallback(callback)
        if progress_bar:
            from vinepaper.agents.progress import ProgressBar

            callback = CallbackList([c for c in (callback, ProgressBar()) if c is not None])
        if callback is not None:
            callback.init_callback(self)
        if self._last_obs is None:
            self.env.seed(self.seed)
            self._last_obs = self.env.reset()
            self._starts = np.ones(n, dtype=bool)
            self._state = None
        if reset_num_timesteps:
            self.num_timesteps = 0
        end = self.num_timesteps + total_timesteps
        total_timesteps = end  # as SB3 after _setup_learn: callbacks (SB3's progress bar) read the absolute target
        if callback is not None:
            callback.on_training_start(locals(), globals())
        t0 = time.perf_counter()
        step = 0
        while self.num_timesteps < end:
            obs = self._last_obs
            if self.num_timesteps < cfg.learning_starts:
                if cfg.warmup == "random":
                    action = self.rng.uniform(-cfg.action_scale, cfg.action_scale, (n, ACT_DIM)).astype(np.float32)
                else:
                    if self.warmup_policy is None:
                        raise ValueError(f"warmup={cfg.warmup!r} needs a warm-up policy: set model.warmup_policy "
                                         "(vinepaper.experiments.demos.TrackerWarmup(); training attaches it)")
                    action = self.warmup_policy.act(self.env, self._starts)
                self._state = None
            else:
                action, self._state = self._explore(obs, self._state, self._starts)
            new_obs, rewards, dones, infos = self.env.step(action)
            truncated = np.array([bool(info.get("TimeLimit.truncated", False)) for info in infos]) & dones
            terminal = {i: infos[i]["terminal_observation"] for i in np.flatnonzero(dones)}
            self.buffer.add(obs, action, rewards, dones & ~truncated, truncated, terminal)
            self._last_obs, self._starts = new_obs, dones
            self.num_timesteps += n
            step += 1
            ready = len(self.buffer) >= n * (cfg.seq_len + 2)
            # the update phase counts the run's vector steps, not this call's: a resumed run keeps its rhythm
            if self.num_timesteps >= cfg.learning_starts and ready and (self.num_timesteps // n) % cfg.train_freq == 0:
                for _ in range(cfg.gradient_steps):
                    batch = self.buffer.sample(cfg.batch_size, self.rng)
                    with self._precision():
                        stats = self._update(batch)
                    self._n_updates += 1
                if self._n_updates % 100 == 0:
                    for k, v in stats.items():
                        self.logger.record(f"train/{k}", v)
                    self.logger.record("train/n_updates", self._n_updates)
                    self.logger.record("time/fps", int(step * n / max(time.perf_counter() - t0, 1e-9)))
                if self._n_updates % 1000 == 0:
                    self.logger.dump(self.num_timesteps)
            if callback is not None:
                callback.update_locals(locals())
                if not callback.on_step():
                    break
        if callback is not None:
            callback.on_training_end()
        self.logger.record("time/fps", int(step * n / max(time.perf_counter() - t0, 1e-9)))
        return self

    def _ensure_buffer(self) -> SequenceReplayBuffer:
        if self.buffer is None:
            cfg = self.config
            self.buffer = SequenceReplayBuffer(cfg.buffer_size, self.env.num_envs, cfg.seq_len, device=self.device)
        return self.buffer

    def save_replay_buffer(self, path) -> None:
        """Save the replay buffer (for resuming a run exactly where it stopped)."""
        if self.buffer is not None:
            self.buffer.save(path)

    def load_replay_buffer(self, path) -> None:
        self._ensure_buffer().load(path)

    def _explore(self, obs, state, starts):
        action, state = self.predict(obs, state, starts, deterministic=False)
        return action.astype(np.float32), state

    def _precision(self):
        """The updates' autocast context (``config.precision``): bfloat16 matmuls and LSTMs, or nothing."""
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.config.precision == "bf16")

    @staticmethod
    def _clip_grad_step(opt, params, max_norm):
        torch.nn.utils.clip_grad_norm_(params, max_norm)
        opt.step()

    # ------------------------------------------------------------------------------------------ save/load
    def save(self, path) -> Path:
        """Save weights, optimiser states and settings (no replay buffer) as a data-only tensor file
        (:mod:`vinepaper.agents.savefile`) and return where. The file is a ``.safetensors`` whatever name is asked:
        ``"x.zip"`` (SB3's name, as ``CheckpointCallback`` asks) and ``"x"`` are written as ``x.safetensors``, so no
        file named like SB3's zip holds something SB3 cannot read (:func:`vinepaper.agents.policyfile.export_sb3_zip`
        writes a real zip of a policy for SB3's tools)."""
        from vinepaper.agents import savefile

        path = own_name(path)
        tree = {k: m.state_dict() for k, m in self._modules().items()}
        tree.update({f"opt_{k}": o.state_dict() for k, o in self._optimizers().items()})
        meta = {"kind": "agent", "algo": self.algo, "config": dict(self.config.__dict__), "seed": self.seed,
                "num_timesteps": self.num_timesteps, "n_updates": self._n_updates, **self._extra_data()}
        return savefile.save(path, tree, meta)

    def save_policy(self, path) -> None:
        """Save only what acting needs (the actor's weights and the settings): a small policy file for sharing."""
        from vinepaper.agents.policyfile import write_policy

        write_policy(self, path)

    def get_runtime(self) -> dict:
        """The learning loop's state beyond weights and buffer (last observation, episode starts, LSTM state,
        exploration noise, generator, counters), for an exact resume; :meth:`set_runtime` puts it back."""
        return {"last_obs": self._last_obs, "starts": self._starts,
                "state": None if self._state is None else self._state.lstm, "ou": self._ou,
                "rng": self.rng.bit_generator.state, "num_timesteps": self.num_timesteps,
                "n_updates": self._n_updates}

    def set_runtime(self, data: dict) -> None:
        arr = lambda v: None if v is None else np.array(v)  # noqa: E731
        self._last_obs, self._starts, self._ou = arr(data["last_obs"]), arr(data["starts"]), arr(data["ou"])
        self.rng.bit_generator.state = data["rng"]
        self.num_timesteps, self._n_updates = int(data["num_timesteps"]), int(data["n_updates"])
        st = data["state"]
        self._state = None if st is None else RecurrentState(
            tuple(tuple(t.to(self.device) for t in pair) for pair in st))

    def _extra_data(self) -> dict:
        return {}

    def _load_extra(self, data: dict) -> None:
        pass

    @classmethod
    def load(cls, path, env=None, device: str = "auto", **_: Any):
        """An agent from :meth:`save` (to act or to train on) or a policy file from :meth:`save_policy` (to act).

        Data only: SB3 zips and other files are refused before anything in them is read
        (:func:`vinepaper.agents.savefile.load`).
        """
        from vinepaper.agents import savefile
        from vinepaper.config import from_dict

        if not Path(path).exists() and own_name(path).exists():  # the name save() was asked for: SB3's habit
            path = own_name(path)
        meta = savefile.read_meta(path)["meta"]
        if meta.get("algo") != cls.algo:
            raise ValueError(f"{path} holds a {meta.get('algo')!r} model, not {cls.algo!r}")
        if meta.get("kind") == "policy":
            if env is not None:
                raise ValueError(f"{path} holds only a policy's weights (save_policy), which cannot train on: "
                                 "load it without env= to act, or resume from a full save or checkpoint")
            from vinepaper.agents.policyfile import read_policy

            return read_policy(cls.algo, path, device=device, dtype="float32")
        if meta.get("kind") != "agent":
            raise ValueError(f"{path} holds a {meta.get('kind')!r}, not a {cls.algo} agent")
        params, meta = savefile.load(path)
        model = cls(env, from_dict(OffPolicyConfig, meta["config"]), seed=meta["seed"], device=device)
        try:
            for k, m in model._modules().items():
                m.load_state_dict(params[k])
            for k, o in model._optimizers().items():
                if f"opt_{k}" in params:
                    o.load_state_dict(params[f"opt_{k}"])
        except (KeyError, RuntimeError, ValueError) as exc:
            raise savefile.SaveFileError(f"{path} does not hold a {cls.algo} agent of vinepaper's shape: "
                                         f"{str(exc).splitlines()[0]}") from None
        model.num_timesteps = int(meta["num_timesteps"])
        model._n_updates = int(meta["n_updates"])
        model._load_extra(meta)
        return model

    # --------------------------------------------------------------------------------------------- helpers
    def _masked_mean(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return (x * mask).sum() / mask.sum().clamp(min=1.0)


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
        obs, act = b.observations, b.actions.clamp(-s, s) / s
        L = act.shape[1]
        obs_now, obs_next = _windows(obs, L)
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
        qs = [q(obs_now, act)[0] for q in self.critics]
        critic_loss = sum(self._masked_mean((q - target) ** 2, b.mask) for q in qs)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self._clip_grad_step(self.critic_opt, self.critics.parameters(), cfg.max_grad_norm)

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
        obs, act = b.observations, b.actions.clamp(-s, s) / s
        L = act.shape[1]
        obs_now, obs_next = _windows(obs, L)
        with torch.no_grad():
            a_next, _ = self.actor_target(obs)
            noise = (torch.randn_like(a_next) * cfg.target_noise).clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
            a_next = ((a_next[:, 1:] + noise[:, 1:]).clamp(-s, s) / s).contiguous()
            q_next = torch.min(*(qt(obs_next, a_next)[0] for qt in self.critics_target))
            target = b.rewards + cfg.gamma * (1 - b.terminated) * q_next
        qs = [q(obs_now, act)[0] for q in self.critics]
        critic_loss = sum(self._masked_mean((q - target) ** 2, b.mask) for q in qs)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self._clip_grad_step(self.critic_opt, self.critics.parameters(), cfg.max_grad_norm)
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

