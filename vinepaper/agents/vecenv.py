"""The batched Stable-Baselines3 shell over the pure MDP functions of :mod:`vinepaper.sim.mdp`.

:class:`VineyardVecEnv` steps N robots with one numpy call; robot ``i`` behaves step for step like a
:class:`vinepaper.sim.env.VineyardNavEnv` reset with ``seed + i``. It lives with the agents because it is an SB3
``VecEnv`` (importing SB3 imports torch); the dynamics, observation, reward and episode end are the ones the
gymnasium env uses.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from vinepaper.sim import mdp
from vinepaper.sim.env import action_space, make_task, observation_space
from vinepaper.sim.mdp import REASONS, MDPParams
from vinepaper.sim.tasks import Task
from vinepaper.sim.terrain import PassabilityMap


class VineyardVecEnv(VecEnv):
    """N robots in one batched environment, an SB3 ``VecEnv``.

    Auto-resets as SB3 expects: a robot whose episode ended is reset at once; its last observation is in
    ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` tells a truncation. Every
    info also carries ``end_reason`` and ``is_success`` at episode end. The reward terms of the last step are
    in :attr:`last_terms` (arrays), kept out of the per-robot dicts for speed.

    :param num_envs: number of robots.
    :param map_source: as for :func:`~vinepaper.sim.env.make_task`.
    :param params: MDP parameters.
    :param seed: robot ``i`` uses ``seed + i``, as SB3's ``VecEnv.seed``.
    """

    def __init__(self, num_envs: int, map_source: str | PassabilityMap | Task = "auto", *,
                 params: MDPParams | dict | None = None, seed: int | None = None, task_seed: int = 0,
                 render_mode: str | None = None) -> None:
        from vinepaper.config import from_dict

        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs (robots) must be a whole number >= 1, got {num_envs!r}")
        self.params = params if isinstance(params, MDPParams) else from_dict(MDPParams, params)
        self.task = make_task(map_source, seed=task_seed)
        self.render_mode = render_mode
        super().__init__(num_envs, observation_space(self.params), action_space(self.params))
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._pending_seeds: list[int | None] = [None] * num_envs
        if seed is not None:
            self.seed(seed)
        self.state: mdp.NavState | None = None
        self._actions: np.ndarray | None = None
        self.last_terms: dict[str, np.ndarray] = {}

    # -- SB3 VecEnv API --------------------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed robot ``i`` with ``seed + i`` at the next :meth:`reset`, as SB3's ``VecEnv.seed`` does (with
        ``seed=None``, a seed drawn from numpy's global generator, as there)."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))  # noqa: NPY002  (as SB3)
        self._pending_seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._pending_seeds)

    def _apply_seeds(self) -> None:
        for i, s in enumerate(self._pending_seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
        self._pending_seeds = [None] * self.num_envs

    def _draw(self, indices) -> mdp.NavState:
        draws = [self.task.sample(self._rngs[i], self.params.resolution) for i in indices]
        k = np.array([d[0] for d in draws])
        start = np.array([d[1] for d in draws], dtype=np.float64)
        goal = np.array([d[2] for d in draws], dtype=np.float64)
        theta = np.array([d[3] for d in draws])
        return mdp.reset_state(k, start, goal, theta, self.params)

    def reset(self) -> np.ndarray:
        self._apply_seeds()
        self.state = self._draw(range(self.num_envs))
        return mdp.observe(self.state, self.task.maps, self.params)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_batch(self, actions) -> tuple[mdp.Transition, np.ndarray, np.ndarray, np.ndarray]:
        """One step of every robot, the robots whose episode ended reset in the same step (the core of both
        shells, this SB3 VecEnv and gymnasium's :class:`VineyardVectorEnv`).

        :return: ``(transition, obs, ended, final_obs)``: the MDP transition, the observations after the resets,
            the indices of the robots that ended, and their final observations (a copy, one row each).
        """
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        tr = mdp.transition(self.state, actions, self.task.maps, self.params, inplace=True)
        done = tr.terminated | tr.truncated
        obs = tr.obs
        state = tr.state
        idx = np.flatnonzero(done)
        final = obs[idx].copy()
        if idx.size:
            fresh = self._draw(idx)
            # goal, d0 and map_id are shared with the previous state: copy before writing rows into them
            state = mdp.NavState(state.robot, state.map_id.copy(), state.goal.copy(), state.d0.copy(),
                                 state.d_prev, state.t, state.history)
            mdp.assign(state, idx, fresh)
            obs[idx] = mdp.observe(fresh, self.task.maps, self.params)
        self.state = state
        self.last_terms = tr.terms
        return tr, obs, idx, final

    def step_wait(self):
        tr, obs, ended, final = self.step_batch(self._actions)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for j, i in enumerate(ended):
            infos[i] = {
                "terminal_observation": final[j],
                "TimeLimit.truncated": bool(tr.truncated[i] and not tr.terminated[i]),
                "end_reason": REASONS[int(tr.reason[i])],
                "is_success": bool(tr.reason[i] == mdp.GOAL),
            }
        return obs, tr.reward.astype(np.float32), tr.terminated | tr.truncated, infos

    def close(self) -> None:
        return None

    # -- exact resume -----------------------------------------------------------------------------------
    def get_runtime(self) -> dict:
        """Everything this env's future depends on (the robots' MDP state, each robot's generator, pending
        seeds), as plain data and arrays, for a checkpoint; :meth:`set_runtime` puts it back."""
        state = None if self.state is None else {k: np.array(getattr(self.state, k))
                                                 for k in mdp.NavState.__dataclass_fields__}
        return {"state": state, "rngs": [g.bit_generator.state for g in self._rngs],
                "pending_seeds": list(self._pending_seeds)}

    def set_runtime(self, data: dict) -> None:
        if not isinstance(data, dict) or not {"rngs", "pending_seeds", "state"} <= set(data):
            raise ValueError("not a VineyardVecEnv runtime record (get_runtime() writes one)")
        if len(data["rngs"]) != self.num_envs:
            raise ValueError(f"a checkpoint of {len(data['rngs'])} robots cannot resume an env of {self.num_envs}")
        for g, st in zip(self._rngs, data["rngs"], strict=True):
            g.bit_generator.state = st
        self._pending_seeds = list(data["pending_seeds"])
        st = data["state"]
        self.state = None if st is None else mdp.NavState(**{k: np.array(v) for k, v in st.items()})

    # The robots share one environment object (one task, one set of parameters), so an attribute or a method
    # is the same for every robot: the lists below hold one entry per requested robot.
    def _indices(self, indices) -> list[int]:
        idx = list(self._get_indices(indices))
        bad = [i for i in idx if not (isinstance(i, int | np.integer) and 0 <= i < self.num_envs)]
        if bad:
            raise IndexError(f"robot index {bad[0]!r} out of range: this VecEnv has robots 0-{self.num_envs - 1}")
        return [int(i) for i in idx]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """``attr_name`` of the robots ``indices`` (all by default): one shared value, once per robot."""
        idx = self._indices(indices)
        value = getattr(self, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set ``attr_name`` for every robot. The robots share it, so ``indices`` must name all of them."""
        idx = self._indices(indices)
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(f"the robots of a VineyardVecEnv share {attr_name!r}: it can be set for all "
                             f"{self.num_envs} robots (indices=None), not for {idx}")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call the shared ``method_name`` once and return its result for each robot of ``indices``."""
        idx = self._indices(indices)
        if not idx:
            return []
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        from vinepaper.sim.render import render_frame

        s = self.state
        return [render_frame(self.task.segments[int(s.map_id[i])].map.grid, s.robot[i], s.goal[i])
                for i in range(self.num_envs)]


class VineyardVectorEnv(gym.vector.VectorEnv):
    """gymnasium's vector API over the same batched step: ``gymnasium.make_vec("vinepaper/VineyardNav-v0",
    num_envs=N)`` returns one. Robot ``i`` reset with ``seed`` behaves step for step like a
    :class:`~vinepaper.sim.env.VineyardNavEnv` reset with ``seed + i`` (as ``SyncVectorEnv`` seeds its envs).

    Autoreset: ``SAME_STEP`` (a robot whose episode ended starts its next one in the same step), declared in
    ``metadata["autoreset_mode"]``. At those robots ``infos`` holds ``final_obs``, ``end_reason`` and
    ``is_success``, each with its ``_<key>`` mask, as gymnasium's vector envs report them.

    :param num_envs: number of robots.
    :param map_source, params, task_seed, render_mode, overrides: as for
        :class:`~vinepaper.sim.env.VineyardNavEnv` (``overrides``: fields of :class:`MDPParams`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20,
                "autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, map_source: str | PassabilityMap | Task = "auto", *,
                 render_mode: str | None = None, params: MDPParams | dict | None = None, task_seed: int = 0,
                 **overrides) -> None:
        from gymnasium.vector.utils import batch_space

        from vinepaper.sim.env import mdp_params

        base = mdp_params(params, overrides, render_mode)
        self.batch = VineyardVecEnv(num_envs, map_source, params=base, task_seed=task_seed)
        self.num_envs, self.render_mode, self.params = int(num_envs), render_mode, base
        self.single_observation_space = observation_space(base)
        self.single_action_space = action_space(base)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if options:
            raise ValueError("VineyardVectorEnv.reset takes no options (a start or goal is per robot: use "
                             "gymnasium.make for one robot with options)")
        if isinstance(seed, int | np.integer):
            self.batch.seed(int(seed))  # robot i: seed + i, as SyncVectorEnv seeds its envs
        elif seed is not None:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs one seed or {self.num_envs}, got {len(seeds)}")
            self.batch._pending_seeds = seeds
        return self.batch.reset(), {}

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4) (robots x torques in N m), got {a.shape}")
        tr, obs, ended, final_obs = self.batch.step_batch(a)
        infos: dict[str, Any] = {}
        if ended.size:
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[ended] = True
            final = np.full(self.num_envs, None, dtype=object)
            for j, i in enumerate(ended):
                final[i] = final_obs[j]
            reasons = np.full(self.num_envs, "", dtype=object)
            reasons[ended] = [REASONS[int(r)] for r in tr.reason[ended]]
            infos = {"final_obs": final, "_final_obs": mask, "end_reason": reasons, "_end_reason": mask,
                     "is_success": tr.reason == mdp.GOAL, "_is_success": mask}
        return obs, tr.reward.astype(np.float64), tr.terminated.copy(), tr.truncated.copy(), infos

    def render(self):
        if self.render_mode != "rgb_array" or self.batch.state is None:
            return None
        return tuple(self.batch.get_images())

    def close_extras(self, **kwargs) -> None:
        self.batch.close()
