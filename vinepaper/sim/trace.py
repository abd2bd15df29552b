"""The record of one rollout (:class:`Trace`) and the files evaluations keep: traces as ``.npz``, result rows
as JSON. Data only (no pickles); everything that reads results (:mod:`vinepaper.analysis`) reads them here.

File names inside a run directory: ``trace-<scenario>.npz`` (the test protocol's rollout of each scenario),
``segment-<scenario>-<k>.npz`` (Fig. 3's single-leg rollouts) and ``evaluation.json`` (one row per scenario).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vinepaper.io import atomic_write, jsonable, write_text

TRACE_FIELDS = ("x", "y", "theta", "v", "omega", "tau_fl", "tau_fr", "tau_rl", "tau_rr", "impassability",
                "t_diff", "reward", "waypoint")
_ARRAYS = ("states", "actions", "impassability", "t_diff", "rewards", "waypoint", "reached")


@dataclass(frozen=True)
class Trace:
    """What happened at every control step of one rollout.

    :param states: ``(T + 1, 7)`` robot states (x, y [m], theta [rad], v [m/s], omega [rad/s], z [m], z' [m/s]),
        the initial one first.
    :param actions: ``(T, 4)`` torques [N m] as applied (clipped to the action limit).
    :param impassability: ``(T + 1,)`` [%] mean passability of the 5 x 5 cells around the robot (the metric).
    :param t_diff: ``(T,)`` [-] the hitbox mean the reward's v_safe uses.
    :param rewards: ``(T,)``.
    :param waypoint: ``(T,)`` index of the waypoint active during each step.
    :param reached: ``(n_waypoints,)`` the step at which each waypoint was reached (-1: never; the first is 0).
    :param end_reason: ``"goal"`` when the last waypoint was reached, ``"step_limit"``, ``"off_map"`` or
        ``"non_finite"`` (and, for rollouts that stop where the MDP ends an episode, ``"collision"`` or
        ``"entrapment"``).
    :param first_failure: ``(reason, step)`` of the first event the MDP would end an episode on besides the goal
        (collision, entrapment), or ``("none", -1)``.
    :param terms: each reward term (and ``v_safe``, ``distance``) as ``(T,)``; kept in memory only (not saved).
    """

    states: np.ndarray
    actions: np.ndarray
    impassability: np.ndarray
    t_diff: np.ndarray
    rewards: np.ndarray
    waypoint: np.ndarray
    reached: np.ndarray
    end_reason: str
    first_failure: tuple = ("none", -1)
    terms: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def success(self) -> bool:
        return self.end_reason == "goal"

    @property
    def ret(self) -> float:
        """The return: the rewards summed in step order (as an episode accumulates it)."""
        return float(sum(np.asarray(self.rewards, dtype=np.float64).tolist(), 0.0))

    @property
    def points(self) -> np.ndarray:
        """``(T + 1, 2)`` executed positions [m]."""
        return self.states[:, :2]

    def __len__(self) -> int:
        return len(self.actions)

    def table(self) -> dict[str, np.ndarray]:
        """Per-step columns (:data:`TRACE_FIELDS`), one row per control step (the state after the step)."""
        s = self.states[1:]
        cols = dict(zip(("x", "y", "theta", "v", "omega"), s[:, :5].T, strict=True))
        cols.update(dict(zip(("tau_fl", "tau_fr", "tau_rl", "tau_rr"), self.actions.T, strict=True)))
        cols.update(impassability=self.impassability[1:], t_diff=self.t_diff, reward=self.rewards,
                    waypoint=self.waypoint)
        return cols


def save_trace(trace: Trace, path) -> None:
    """The trace as a compressed ``.npz`` (written atomically; ``terms`` are not saved)."""
    arrays = {k: getattr(trace, k) for k in _ARRAYS}
    meta = np.array(json.dumps({"end_reason": trace.end_reason, "first_failure": list(trace.first_failure)}))

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, meta=meta, **arrays)

    atomic_write(Path(path), write)


def load_trace(path) -> Trace:
    """What :func:`save_trace` wrote (numeric arrays and a JSON string; nothing is unpickled)."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        arrays = {k: z[k] for k in _ARRAYS}
    return Trace(**arrays, end_reason=meta["end_reason"], first_failure=tuple(meta["first_failure"]))


def save_results(path, rows: list[dict], **info) -> None:
    """``{"rows": [...], **info}`` as JSON, atomically."""
    write_text(path, json.dumps({"rows": rows, **info}, indent=1, default=jsonable))


def load_results(path) -> dict:
    return json.loads(Path(path).read_text())


def slug(name: str) -> str:
    """A scenario name as it appears in file names."""
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


def trace_path(run_dir, scenario: str) -> Path:
    """Where an evaluation keeps the test trace of ``scenario``."""
    return Path(run_dir) / f"trace-{slug(scenario)}.npz"


def segment_path(run_dir, scenario: str, k: int) -> Path:
    """Where an evaluation keeps Fig. 3's rollout ``k`` of ``scenario``."""
    return Path(run_dir) / f"segment-{slug(scenario)}-{k:02d}.npz"


def segment_paths(run_dir, scenario: str) -> list[Path]:
    return sorted(Path(run_dir).glob(f"segment-{slug(scenario)}-*.npz"))
