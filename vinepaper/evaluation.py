"""Evaluating a trained agent on the held-out test scenarios (paper Sec. 4, facts.md "Test protocol").

The protocol, from the authors' code:

* start at the scenario's first waypoint, heading pi/2, at rest;
* act greedily (``deterministic=True``);
* when the robot is within the acceptance radius (0.3 m) of the active waypoint, the next waypoint becomes
  active, ``d0`` restarts from the current position, and the policy's recurrent state is reset;
* stop at the last waypoint or after 2000 steps.

Collisions and entrapment do not stop the run (they are recorded: the metrics count the collision steps and
the trace keeps the step of the first one); the run stops early only where it cannot go on: off the map or a
non-finite state. Metrics are those the planners get (:func:`vinepaper.metrics.route_metrics`), on the
executed positions, one per control step.

Fig. 3's rollouts are different: one leg at a time, from a random heading (:func:`segment_rollouts`).

Everything is a thin loop over :func:`vinepaper.mdp.transition`, so the dynamics, observation and reward are
the ones the agents were trained on.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import mdp, metrics
from .scenarios import TestScenario
from .terrain import MapStack

TEST_MAX_STEPS = 2000  # [steps] facts.md test protocol
TEST_HEADING = math.pi / 2  # [rad]
TRACE_FIELDS = ("x", "y", "theta", "v", "omega", "tau_fl", "tau_fr", "tau_rl", "tau_rr", "impassability",
                "t_diff", "reward", "waypoint")


@dataclass(frozen=True)
class Trace:
    """What happened at every control step of one rollout.

    :param states: ``(T + 1, 7)`` robot states (x, y [m], theta [rad], v [m/s], omega [rad/s], z [m], z' [m/s]),
        the initial one first.
    :param actions: ``(T, 4)`` torques [N m] as applied (clipped to +-10).
    :param impassability: ``(T + 1,)`` [%] mean passability of the 5 x 5 cells around the robot (the metric).
    :param t_diff: ``(T,)`` [-] the hitbox mean the reward's v_safe uses.
    :param rewards: ``(T,)``.
    :param waypoint: ``(T,)`` index of the waypoint active during each step.
    :param reached: ``(n_waypoints,)`` the step at which each waypoint was reached (-1: never; the first is 0).
    :param end_reason: ``"goal"`` when the last waypoint was reached, ``"step_limit"``, ``"off_map"`` or
        ``"non_finite"``.
    :param first_failure: ``(reason, step)`` of the first event the MDP would end an episode on besides the goal
        (collision, entrapment), or ``("none", -1)``.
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

    @property
    def success(self) -> bool:
        return self.end_reason == "goal"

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


@dataclass(frozen=True)
class Evaluation:
    """One agent on one scenario: the trace and its metrics."""

    scenario: str
    trace: Trace
    metrics: metrics.RouteMetrics
    extra: dict = field(default_factory=dict)

    def row(self) -> dict:
        out = {"scenario": self.scenario, "success": self.trace.success, "end_reason": self.trace.end_reason,
               "waypoints_reached": int((self.trace.reached >= 0).sum()),
               "first_failure": self.trace.first_failure[0], "first_failure_step": self.trace.first_failure[1],
               **self.metrics.as_dict(), **self.extra}
        return out


def _check_policy(policy) -> None:
    if not callable(getattr(policy, "predict", None)):
        raise TypeError(f"policy must have predict(obs, state, episode_start, deterministic) (an SB3 model or "
                        f"policy, or vinepaper.agents.load_policy(...)); got {type(policy).__name__}")


def rollout(policy, grid, waypoints_m, *, theta0: float = TEST_HEADING, max_steps: int = TEST_MAX_STEPS,
            params: mdp.MDPParams | None = None, deterministic: bool = True,
            reset_state_at_waypoint: bool = True) -> Trace:
    """Drive ``policy`` through ``waypoints_m`` ``(n, 2)`` [m] on ``grid`` by the test protocol.

    :param policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)``.
    :param grid: ``(rows, cols)`` passability or a :class:`~vinepaper.terrain.PassabilityMap`.
    :param params: the MDP (its ``max_steps`` is replaced by ``max_steps``).
    """
    _check_policy(policy)
    wps = np.asarray(waypoints_m, dtype=np.float64).reshape(-1, 2)
    if len(wps) < 2:
        raise ValueError(f"a route needs at least two waypoints, got {len(wps)}")
    params = replace(params or mdp.MDPParams(), max_steps=max_steps + 1)
    grid = np.asarray(getattr(grid, "grid", grid))
    maps = MapStack([grid])
    state = mdp.reset_state(0, wps[0], wps[1], theta0, params)
    obs = mdp.observe(state, maps, params)
    active, reached = 1, np.full(len(wps), -1, dtype=np.int64)
    reached[0] = 0
    rstate, start = None, np.ones(1, dtype=bool)
    states, actions, t_diff, rewards, waypoint = [state.robot[0].copy()], [], [], [], []
    end, failure = "step_limit", ("none", -1)
    lim = params.action_limit
    for t in range(max_steps):
        action, rstate = policy.predict(obs, rstate, start, deterministic=deterministic)
        action = np.clip(np.asarray(action, dtype=np.float64).reshape(1, 4), -lim, lim)
        start = np.zeros(1, dtype=bool)
        tr = mdp.transition(state, action, maps, params)
        state, obs = tr.state, tr.obs
        states.append(state.robot[0].copy())
        actions.append(action[0])
        t_diff.append(tr.terms["t_diff"][0])
        rewards.append(tr.reward[0])
        waypoint.append(active)
        reason = mdp.REASONS[int(tr.reason[0])]
        if reason == "goal":
            reached[active] = t + 1
            active += 1
            if active == len(wps):
                end = "goal"
                break
            state = mdp.set_goal(state, wps[active])
            obs = mdp.observe(state, maps, params)
            if reset_state_at_waypoint:
                start = np.ones(1, dtype=bool)
        elif reason in ("off_map", "non_finite"):
            end = reason
            break
        elif reason in ("collision", "entrapment") and failure[0] == "none":
            failure = (reason, t + 1)
    states = np.array(states)
    imp = metrics.impassability_series(grid, states[:, :2])
    return Trace(states, np.array(actions).reshape(-1, 4), imp, np.array(t_diff), np.array(rewards),
                 np.array(waypoint, dtype=np.int64), reached, end, failure)


def evaluate_scenario(policy, scenario: TestScenario, **kwargs) -> Evaluation:
    """:func:`rollout` on a test scenario and its :class:`~vinepaper.metrics.RouteMetrics`."""
    trace = rollout(policy, scenario.map.grid, scenario.waypoints_m, **kwargs)
    m = metrics.route_metrics(scenario.map.grid, trace.points)
    return Evaluation(scenario.name, trace, m)


def segment_rollouts(policy, scenario: TestScenario, *, n_per_leg: int = 1, seed: int = 0,
                     max_steps: int = 1000, params: mdp.MDPParams | None = None) -> list[Trace]:
    """Fig. 3's rollouts: every leg of the scenario on its own, from its first waypoint with a heading drawn
    uniformly in [-pi, pi) (``seed`` fixes the draws), until its goal or ``max_steps``."""
    rng = np.random.default_rng(seed)
    wps = scenario.waypoints_m
    out = []
    for a, b in zip(wps[:-1], wps[1:], strict=True):
        for _ in range(n_per_leg):
            theta = float(rng.uniform(-math.pi, math.pi))
            out.append(rollout(policy, scenario.map.grid, np.stack([a, b]), theta0=theta, max_steps=max_steps,
                               params=params))
    return out


# ------------------------------------------------------------------------------------------------ storage
def atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_trace(trace: Trace, path) -> None:
    """The trace as a compressed ``.npz`` (written atomically)."""
    arrays = {k: getattr(trace, k) for k in ("states", "actions", "impassability", "t_diff", "rewards", "waypoint",
                                             "reached")}
    meta = np.array(json.dumps({"end_reason": trace.end_reason, "first_failure": list(trace.first_failure)}))

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, meta=meta, **arrays)

    atomic_write(Path(path), write)


def load_trace(path) -> Trace:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        arrays = {k: z[k] for k in z.files if k != "meta"}
    return Trace(**arrays, end_reason=meta["end_reason"], first_failure=tuple(meta["first_failure"]))


def save_results(path, rows: list[dict], **info) -> None:
    """``{"rows": [...], **info}`` as JSON, atomically."""
    text = json.dumps({"rows": rows, **info}, indent=1, default=_jsonable)
    atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text))


def load_results(path) -> dict:
    return json.loads(Path(path).read_text())


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"cannot store {type(x).__name__} in a results file")


# -------------------------------------------------------------------------------------------- one agent
def evaluate_agent(policy, scenarios, *, n_per_leg: int = 1, seed: int = 0, **kwargs) -> dict:
    """Everything notebook 05 shows for one trained agent: :func:`evaluate_scenario` on each test scenario and
    :func:`segment_rollouts` on each (Fig. 3).

    :return: ``{"evaluations": [Evaluation], "segments": {scenario: [Trace]}}``.
    """
    evals = [evaluate_scenario(policy, sc, **kwargs) for sc in scenarios]
    segs = {sc.name: segment_rollouts(policy, sc, n_per_leg=n_per_leg, seed=seed) for sc in scenarios}
    return {"evaluations": evals, "segments": segs}


def save_evaluation(out_dir, result: dict, **info) -> Path:
    """Write ``evaluation.json`` (one row per scenario, plus ``info``) and every trace as ``.npz`` beside it.

    The traces go first and the JSON last, each atomically, so an existing ``evaluation.json`` always
    describes a complete set of traces.
    """
    out_dir = Path(out_dir)
    for ev in result["evaluations"]:
        save_trace(ev.trace, out_dir / f"trace-{_slug(ev.scenario)}.npz")
    seg_rows = []
    for name, traces in result["segments"].items():
        for k, tr in enumerate(traces):
            save_trace(tr, out_dir / f"segment-{_slug(name)}-{k:02d}.npz")
            seg_rows.append({"scenario": name, "leg": k, "success": tr.success, "n_steps": len(tr),
                             "path_length_m": metrics.path_length(tr.points)})
    path = out_dir / "evaluation.json"
    save_results(path, [ev.row() for ev in result["evaluations"]], segments=seg_rows, **info)
    return path


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


def trace_path(run_dir, scenario: str) -> Path:
    """Where :func:`save_evaluation` put the test trace of ``scenario``."""
    return Path(run_dir) / f"trace-{_slug(scenario)}.npz"


def segment_paths(run_dir, scenario: str) -> list[Path]:
    return sorted(Path(run_dir).glob(f"segment-{_slug(scenario)}-*.npz"))
