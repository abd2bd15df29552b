"""Small tasks that check agents learn at all, and that recurrent memory works.

Both keep the paper's interface (407 observations, four torques in [-10, 10] N m) so the same agents and
networks run on them unchanged.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vinepaper.sim.layout import ACTION_DIM, ACTION_LIMIT, OBS_DIM


class CueMemoryEnv(gym.Env):
    """A cue (+1 or -1) is shown in ``obs[0]`` on the first step only; ``obs[1]`` is the time ``t / T``. At the
    last of ``T`` steps the reward is +1 if the first torque has the cue's sign, else -1 (0 on other steps).

    An agent without memory sees no cue at the last step and cannot beat chance (mean reward 0); an agent that
    remembers the first step can reach +1.
    """

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 4, always_show: bool = False) -> None:
        self.horizon = horizon
        self.always_show = always_show  # a control: with the cue always visible no memory is needed
        self.observation_space = spaces.Box(-1.0, 1.0, (OBS_DIM,), np.float32)
        self.action_space = spaces.Box(-ACTION_LIMIT, ACTION_LIMIT, (ACTION_DIM,), np.float32)
        self.t = 0
        self.cue = 1.0

    def _obs(self) -> np.ndarray:
        o = np.zeros(OBS_DIM, np.float32)
        o[0] = self.cue if (self.t == 0 or self.always_show) else 0.0
        o[1] = self.t / self.horizon
        return o

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.cue = float(self.np_random.choice([-1.0, 1.0]))
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        done = self.t >= self.horizon
        reward = (1.0 if float(action[0]) * self.cue > 0 else -1.0) if done else 0.0
        return self._obs(), reward, done, False, {"is_success": done and reward > 0}


def open_field_task(size: int = 60, route_m: float = 2.5, n_routes: int = 4, seed: int = 0):
    """An easy navigation task: an open (all-free) square segment with short routes from its centre.

    :return: a :class:`vinepaper.sim.tasks.Task`.
    """
    from vinepaper.sim.scenarios import Segment
    from vinepaper.sim.tasks import Task
    from vinepaper.sim.terrain import PassabilityMap

    rng = np.random.default_rng(seed)
    grid = np.zeros((size, size), np.float32)
    c = size // 2
    routes = []
    for k in range(n_routes):
        ang = 2 * np.pi * k / n_routes + rng.uniform(-0.3, 0.3)
        goal = np.round(np.array([c, c]) + route_m / 0.1 * np.array([np.cos(ang), np.sin(ang)])).astype(int)
        routes.append(((c, c), tuple(goal)))
    seg = Segment("open", PassabilityMap(grid, source="open field"), None, np.array(routes, dtype=np.int64))
    return Task(f"open-field({size}, {route_m} m)", (seg,))
