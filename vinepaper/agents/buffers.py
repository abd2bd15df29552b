"""A sequence replay buffer for recurrent off-policy agents, stored compactly.

Layout: one ring of ``capacity // n_envs`` steps per robot, so each robot's steps stay in order. Per step it keeps
the observation once (7 float32 kinematic values and the 400-cell window as uint8: the map is 8-bit data), the
action, reward, ``terminated`` (kept apart from time-outs, which bootstrap), ``last`` (the episode ended here,
by termination or time-out) and an episode id. The observation that follows a step is the next step's
observation in the same ring, except after the last step of an episode, whose terminal observation goes to a
small side store.

Sampling draws ``batch_size`` windows of ``seq_len`` steps. Each window ends its context at a uniformly drawn
step ``t`` and starts at ``max(t - L + 1, start of t's episode)``: within the first ``L`` steps of an episode the
window begins at the episode's start, where the zero initial state is exact; later, the window is the ``L``
steps up to ``t``. A window never crosses an episode boundary: steps of another episode are masked out, and the
recurrent state starts at zero at the window's first step (see :mod:`vinepaper.agents.recurrent` for why).
Each sample also carries the ``seq_len + 1`` observations ``o_s .. o_{s+L}`` so the target networks can run
over the next observations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

KIN = 7
WIN = 400


class SequenceSamples(NamedTuple):
    """A batch of sequences (tensors): ``observations (B, L + 1, 407)``, ``actions (B, L, 4)``, ``rewards (B, L)``,
    ``terminated (B, L)``, ``mask (B, L)`` (1 where the step belongs to the window's episode), ``slots (B, L)``
    (each step's position in its robot's ring: steps ``< k`` are the first ``k`` a robot stored, until the ring
    wraps, :attr:`SequenceReplayBuffer.full`)."""

    observations: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    mask: torch.Tensor
    slots: torch.Tensor | None = None


def encode_window(window: np.ndarray) -> np.ndarray:
    """Passability values ``k / 255`` as uint8 ``k`` (exact for 8-bit maps)."""
    return np.rint(np.asarray(window) * 255.0).astype(np.uint8)


class SequenceReplayBuffer:
    """Replay of fixed-length sequences from ``n_envs`` parallel robots.

    :param capacity: total transitions kept (split evenly over the robots).
    :param n_envs: number of parallel robots adding one transition each per call of :meth:`add`.
    :param seq_len: steps per sampled sequence (the paper's 10).
    :param obs_dim: 407; the first 7 values are kept as float32, the rest as uint8.
    """

    def __init__(self, capacity: int, n_envs: int, seq_len: int = 10, obs_dim: int = KIN + WIN, act_dim: int = 4,
                 device: str | torch.device = "cpu") -> None:
        if capacity < n_envs * (seq_len + 1):
            raise ValueError(f"capacity {capacity} is too small for {n_envs} robots and sequences of {seq_len}")
        self.n_envs, self.seq_len, self.obs_dim = n_envs, seq_len, obs_dim
        self.size_per_env = capacity // n_envs
        c, n = self.size_per_env, n_envs
        self.kin = np.zeros((n, c, KIN), np.float32)
        self.win = np.zeros((n, c, obs_dim - KIN), np.uint8)
        self.actions = np.zeros((n, c, act_dim), np.float32)
        self.rewards = np.zeros((n, c), np.float32)
        self.terminated = np.zeros((n, c), bool)
        self.last = np.zeros((n, c), bool)
        self.episode = np.zeros((n, c), np.int64)
        self.episode_step = np.zeros((n, c), np.int64)  # steps since the episode began
        self.final_slot = np.full((n, c), -1, np.int32)  # index into the terminal-observation store
        n_final = max(64, c // 4)  # terminal observations: one per episode; older ones may be overwritten
        self.final_kin = np.zeros((n, n_final, KIN), np.float32)
        self.final_win = np.zeros((n, n_final, obs_dim - KIN), np.uint8)
        self.final_owner = np.full((n, n_final), -1, np.int64)  # which step a stored terminal obs belongs to
        self.final_pos = np.zeros(n, np.int64)
        self.pos = 0
        self.full = False
        self._ep_of_env = np.arange(n, dtype=np.int64)  # unique episode ids per robot: id * n + robot
        self._t_of_env = np.zeros(n, np.int64)
        self.device = torch.device(device)

    # ------------------------------------------------------------------------------------------------- size
    def __len__(self) -> int:
        return (self.size_per_env if self.full else self.pos) * self.n_envs

    def nbytes(self) -> int:
        """Bytes held by the buffer's arrays."""
        return sum(a.nbytes for a in (self.kin, self.win, self.actions, self.rewards, self.terminated, self.last,
                                      self.episode, self.episode_step, self.final_slot, self.final_kin,
                                      self.final_win, self.final_owner))

    _ARRAYS = ("kin", "win", "actions", "rewards", "terminated", "last", "episode", "episode_step", "final_slot",
               "final_kin", "final_win", "final_owner", "final_pos", "_ep_of_env", "_t_of_env")

    def save(self, path) -> None:
        """Write the buffer to ``path`` (``.npz``, uncompressed) atomically."""
        from vinepaper.io import atomic_write

        arrays = {k.lstrip("_"): getattr(self, k) for k in self._ARRAYS}
        atomic_write(path, lambda tmp: np.savez(tmp, pos=self.pos, full=self.full, **arrays))

    def load(self, path) -> None:
        """Restore a buffer written by :meth:`save` (same capacity, robots and sequence length)."""
        with np.load(path, allow_pickle=False) as data:
            if data["kin"].shape != self.kin.shape:
                raise ValueError(f"{path}: buffer of shape {data['kin'].shape}, expected {self.kin.shape}")
            loaded = {}
            for k in self._ARRAYS:  # every array of exactly this buffer's shape and kind, checked before any is kept
                a, want = data[k.lstrip("_")], getattr(self, k)
                if a.shape != want.shape or a.dtype.kind != want.dtype.kind:
                    raise ValueError(f"{path}: {k.lstrip('_')} is {a.dtype}{list(a.shape)}, expected "
                                     f"{want.dtype}{list(want.shape)}")
                loaded[k] = a
            pos, full = data["pos"], data["full"]
        capacity, n_final = self.kin.shape[1], self.final_kin.shape[1]
        if pos.shape != () or full.shape != () or not 0 <= int(pos) < capacity:
            raise ValueError(f"{path}: write position {pos!r} outside 0..{capacity - 1}")
        ranges = {"final_slot": (-2, n_final), "final_owner": (-1, capacity), "final_pos": (0, None),
                  "episode_step": (0, None), "_ep_of_env": (0, None), "_t_of_env": (0, None)}
        for k, (lo, hi) in ranges.items():
            a = loaded[k]
            if a.size and (a.min() < lo or (hi is not None and a.max() >= hi)):
                raise ValueError(f"{path}: {k.lstrip('_')} holds values outside {lo}..{'' if hi is None else hi - 1}")
        for k, a in loaded.items():
            getattr(self, k)[...] = a
        self.pos, self.full = int(pos), bool(full)

    # -------------------------------------------------------------------------------------------------- add
    def add(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, terminated: np.ndarray,
            truncated: np.ndarray, terminal_obs: dict[int, np.ndarray] | None = None) -> None:
        """Store one step of every robot: ``obs (n, 407)`` observed before ``action (n, 4)``.

        :param terminal_obs: ``{robot: observation}`` for robots whose episode ended at this step.
        """
        p = self.pos
        self.kin[:, p] = obs[:, :KIN]
        self.win[:, p] = encode_window(obs[:, KIN:])
        self.actions[:, p] = action
        self.rewards[:, p] = reward
        self.terminated[:, p] = terminated
        done = np.asarray(terminated, bool) | np.asarray(truncated, bool)
        self.last[:, p] = done
        self.episode[:, p] = self._ep_of_env
        self.episode_step[:, p] = self._t_of_env
        self._t_of_env += 1
        self.final_slot[:, p] = -1
        for i, o in (terminal_obs or {}).items():
            k = self.final_pos[i] % self.final_kin.shape[1]
            old = self.final_owner[i, k]
            if old >= 0 and self.final_slot[i, old] == k:
                self.final_slot[i, old] = -2  # its terminal observation was overwritten; never sampled
            self.final_kin[i, k] = o[:KIN]
            self.final_win[i, k] = encode_window(o[KIN:])
            self.final_owner[i, k] = p
            self.final_slot[i, p] = k
            self.final_pos[i] += 1
        # new episode ids for robots that finished
        if done.any():
            self._ep_of_env[done] += self.n_envs
            self._t_of_env[done] = 0
        self.pos = (p + 1) % self.size_per_env
        self.full = self.full or self.pos == 0

    # ----------------------------------------------------------------------------------------------- sample
    def _obs(self, env, idx):
        return np.concatenate([self.kin[env, idx], self.win[env, idx].astype(np.float32) / 255.0], axis=-1)

    def sample(self, batch_size: int, rng: np.random.Generator, first: int | None = None) -> SequenceSamples:
        """``batch_size`` windows of ``seq_len`` steps, uniformly over valid window starts.

        ``first``: draw only from each robot's first ``first`` slots (the warm-up's demonstrations), which must
        not have been overwritten yet.
        """
        L, c = self.seq_len, self.size_per_env
        filled = c if self.full else self.pos
        if first is not None:
            if self.full:
                raise ValueError("the buffer has wrapped: its first slots no longer hold the first steps")
            filled = min(filled, int(first))
        if filled <= L + 1:
            raise ValueError("not enough transitions in the buffer to sample a sequence")
        oldest = self.pos if self.full else 0
        env = rng.integers(self.n_envs, size=batch_size)
        # offsets are counted from the oldest stored step; a step needs its successor stored (offset <= filled - 2)
        o_t = rng.integers(filled - 1, size=batch_size)
        idx_t = (oldest + o_t) % c
        o_s = np.maximum(np.maximum(o_t - (L - 1), o_t - self.episode_step[env, idx_t]), 0)
        o_s = np.minimum(o_s, filled - 2)
        offs = o_s[:, None] + np.arange(L + 1)[None]  # (B, L + 1)
        in_store = offs <= filled - 1
        steps = (oldest + np.minimum(offs, filled - 1)) % c
        start = steps[:, 0]
        e = env[:, None]
        same = self.episode[e, steps] == self.episode[env, start][:, None]
        mask = same[:, :L] & in_store[:, 1:]  # the step's successor must be stored
        # a step is valid only if no earlier step of the window was the episode's last
        last = self.last[e, steps[:, :L]]
        ended_before = np.cumsum(last, axis=1) - last
        mask &= ended_before == 0
        obs = self._obs(e, steps)  # (B, L + 1, 407): next obs by default
        # after the last step of an episode the next observation is the stored terminal observation
        fin = self.final_slot[e, steps[:, :L]]
        hit = last & mask & (fin >= 0)
        if hit.any():
            b, k = np.nonzero(hit)
            slot = fin[b, k]
            obs[b, k + 1, :KIN] = self.final_kin[env[b], slot]
            obs[b, k + 1, KIN:] = self.final_win[env[b], slot].astype(np.float32) / 255.0
        lost = last & mask & (fin < 0)  # terminal observation overwritten: drop that step
        mask &= ~lost
        t = lambda a, dtype=torch.float32: torch.as_tensor(a, dtype=dtype, device=self.device)  # noqa: E731
        return SequenceSamples(t(obs), t(self.actions[e, steps[:, :L]]), t(self.rewards[e, steps[:, :L]]),
                               t(self.terminated[e, steps[:, :L]]), t(mask), t(steps[:, :L], torch.int64))
