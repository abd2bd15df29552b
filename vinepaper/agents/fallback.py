"""The fallback switch (beyond the paper, ``docs/model.md#fallback``): a path-conditioned agent that hands the robot
to the pure-pursuit tracker near rough ground.

At every control step, for each robot, the switch reads ``T_ahead``, the mean impassability of :data:`POINTS` points
over :data:`DISTANCE` m ahead of the robot along its direction of travel
(:func:`vinepaper.sim.mdp.lookahead_impassability`, the look-ahead safe-speed term's own measure). Where ``T_ahead
>= threshold`` the robot gets the tracker's torque on weighted A*'s path (the residual agent's action with its
residual zeroed); elsewhere the agent's. One threshold, chosen on the validation legs
(:mod:`vinepaper.experiments.fallback`), makes it a controller of its own; ``threshold > 1`` never switches (the
agent alone), ``threshold = 0`` always does (the tracker alone).
"""

from __future__ import annotations

import math

import numpy as np

from vinepaper.agents.pathfollow import PathPolicy

DISTANCE = 1.0  # [m] the look-ahead's length along the direction of travel
POINTS = 5  # points over it (every 0.2 m: two map cells)


class FallbackPolicy:
    """``inner`` (a :class:`~vinepaper.agents.pathfollow.PathPolicy`) with the tracker taking over where the
    look-ahead impassability is at least ``threshold`` (module docstring). Driven by the one episode loop as
    ``inner`` is (:meth:`observe_state` before each :meth:`predict`); :attr:`history` holds, per step predicted,
    where the tracker drove (:meth:`shares`): one instance drives one batch of legs."""

    def __init__(self, inner: PathPolicy, threshold: float, *, distance: float = DISTANCE, points: int = POINTS):
        if not isinstance(inner, PathPolicy):
            from vinepaper.agents.registry import AGENTS

            raise TypeError(f"the fallback switch wraps a path-conditioned agent's PathPolicy, got "
                            f"{type(inner).__name__}: only "
                            f"{' and '.join(a for a, s in AGENTS.items() if s.path is not None)} follow a path")
        if not (isinstance(threshold, int | float) and math.isfinite(threshold) and threshold >= 0):
            raise ValueError(f"the fallback threshold is an impassability >= 0 (above 1: never), got {threshold!r}")
        self.inner, self.threshold = inner, float(threshold)
        self.distance, self.points = float(distance), int(points)
        self.history: list[np.ndarray] = []
        self._seen = None

    def observe_state(self, state, maps, params, active=None) -> None:
        """The robots' :class:`vinepaper.sim.mdp.NavState` on ``maps`` before the next :meth:`predict` (for the
        switch and for ``inner``)."""
        self._seen = (state, maps, params)
        self.inner.observe_state(state, maps, params, active)

    def takes_over(self) -> np.ndarray:
        """``(N,)`` where the tracker drives the next step, for the states last shown."""
        from vinepaper.sim.mdp import lookahead_impassability

        if self._seen is None:
            raise RuntimeError("the fallback switch needs the robots' states: drive it with "
                               "vinepaper.experiments.evaluation.drive, which calls observe_state() before each step")
        nav, maps, params = self._seen
        t_ahead = lookahead_impassability(nav.robot, nav.map_id, maps, self.distance, self.points, params.resolution)
        return t_ahead >= self.threshold

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        torque, state = self.inner.predict(observation, state, episode_start, deterministic)
        switch = self.takes_over()
        base = np.stack([f.pursuit.torque for f in self.inner.followers])
        self.history.append(switch)
        return np.where(switch[:, None], base, torque), state

    def shares(self, n_steps) -> np.ndarray:
        """``(N,)`` the share of its first ``n_steps[i]`` steps on which the tracker drove robot i (0 for a robot
        that took no step)."""
        h = np.stack(self.history) if self.history else np.zeros((0, len(n_steps)), dtype=bool)
        return np.array([h[:int(k), i].mean() if k > 0 else 0.0 for i, k in enumerate(n_steps)])
