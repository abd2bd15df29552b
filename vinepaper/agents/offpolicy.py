"""The recurrent off-policy learner that recurrent SAC and TD3 (:mod:`.recurrent`) share, built on
Stable-Baselines3's building blocks.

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

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.utils import get_device, set_random_seed

from vinepaper.agents.buffers import SequenceReplayBuffer
from vinepaper.agents.common import (
    RecurrentState,
    _layers,
    _warn_if_bf16_emulated,
    _windows,
    _wrap_env,
    _zero_where,
    own_name,
)
from vinepaper.agents.registry import OffPolicyConfig
from vinepaper.sim.layout import ACTION_DIM as ACT_DIM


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
                                         "(vinepaper.agents.demos.TrackerWarmup(); make_agent attaches it)")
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

    def _sequences(self, b):
        """A sampled batch's observations, its actions clipped and scaled to [-1, 1], its length L and the two
        windows over the observations (o_0 .. o_{L-1} and o_1 .. o_L) that the critics read."""
        s = self.config.action_scale
        obs, act = b.observations, b.actions.clamp(-s, s) / s
        L = act.shape[1]
        return obs, act, L, *_windows(obs, L)

    def _critic_step(self, obs_now, act, target, mask) -> torch.Tensor:
        """One step of the twin critics toward ``target`` (the masked squared error, gradients clipped)."""
        qs = [q(obs_now, act)[0] for q in self.critics]
        critic_loss = sum(self._masked_mean((q - target) ** 2, mask) for q in qs)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self._clip_grad_step(self.critic_opt, self.critics.parameters(), self.config.max_grad_norm)
        return critic_loss
