"""The batched Stable-Baselines3 shell over the pure MDP functions of :mod:`vinepaper.sim.mdp`.

:class:`VineyardVecEnv` steps N robots with one numpy call; robot ``i`` behaves step for step like a
:class:`vinepaper.sim.env.VineyardNavEnv` reset with ``seed + i``. It lives with the agents because it is an SB3
``VecEnv`` (importing SB3 imports torch); the dynamics, observation, reward and episode end are the ones the
gymnasium env uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from vinepaper.sim import mdp
from vinepaper.sim.env import action_space, make_task, observation_space
from vinepaper.sim.mdp import REASONS, MDPParams, Task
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

    def step_wait(self):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        tr = mdp.transition(self.state, self._actions, self.task.maps, self.params, inplace=True)
        done = tr.terminated | tr.truncated
        obs = tr.obs
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        state = tr.state
        if done.any():
            idx = np.flatnonzero(done)
            fresh = self._draw(idx)
            # goal, d0 and map_id are shared with the previous state: copy before writing rows into them
            state = mdp.NavState(state.robot, state.map_id.copy(), state.goal.copy(), state.d0.copy(),
                                 state.d_prev, state.t, state.history)
            for i in idx:
                infos[i] = {
                    "terminal_observation": obs[i].copy(),
                    "TimeLimit.truncated": bool(tr.truncated[i] and not tr.terminated[i]),
                    "end_reason": REASONS[int(tr.reason[i])],
                    "is_success": bool(tr.reason[i] == mdp.GOAL),
                }
            mdp.assign(state, idx, fresh)
            obs[idx] = mdp.observe(fresh, self.task.maps, self.params)
        self.state = state
        self.last_terms = tr.terms
        return obs, tr.reward.astype(np.float32), done, infos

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
