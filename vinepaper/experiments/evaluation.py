"""Running a policy through the MDP: the one episode loop (:func:`drive`, batched over robots) behind the test
protocol (:func:`rollout`, one robot), the periodic evaluation on the training routes, the notebooks' example
episodes and the benchmark's legs and controllers (paper Sec. 4; the protocol is ``docs/model.md#test-protocol``).

The protocol, from the authors' code:

* start at the scenario's first waypoint, heading pi/2, at rest;
* act greedily (``deterministic=True``);
* when the robot is within the acceptance radius (0.3 m) of the active waypoint, the next waypoint becomes
  active, ``d0`` restarts from the current position, and the policy's recurrent state is reset;
* stop at the last waypoint or after 2000 steps.

Collisions and entrapment do not stop the run (recorded: the metrics count the collision steps, the trace keeps
the first one's step); it stops early only off the map or at a non-finite state. Metrics are the planners'
(:func:`vinepaper.sim.metrics.route_metrics`) on the executed positions. Fig. 3's rollouts drive one leg at a
time from a random heading (:func:`segment_rollouts`); training's periodic evaluation (:func:`evaluate_on_routes`)
stops where the MDP ends an episode (``until="episode"``). All are one loop over
:func:`vinepaper.sim.mdp.transition`: the dynamics, observation and reward the agents were trained on.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vinepaper.sim import mdp, metrics
from vinepaper.sim.layout import TEST_HEADING, TEST_MAX_STEPS  # the test protocol's (docs/model.md#test-protocol)
from vinepaper.sim.scenarios import Scenario
from vinepaper.sim.tasks import Task
from vinepaper.sim.terrain import MapStack
from vinepaper.sim.trace import Trace, save_results, save_trace, segment_path, trace_path

#: The protocol's constants, defined here only (the benchmark's leg protocol reads them; docs/model.md#test-protocol)
UNTIL = ("route", "episode")


@dataclass(frozen=True)
class Evaluation:
    """One agent on one scenario: the trace and its metrics."""

    scenario: str
    trace: Trace
    metrics: metrics.RouteMetrics

    def row(self) -> dict:
        return {"scenario": self.scenario, "success": self.trace.success, "end_reason": self.trace.end_reason,
                "waypoints_reached": int((self.trace.reached >= 0).sum()),
                "first_failure": self.trace.first_failure[0], "first_failure_step": self.trace.first_failure[1],
                **self.metrics.as_dict()}


def _check_policy(policy) -> None:
    if not callable(getattr(policy, "predict", None)):
        raise TypeError(f"policy must have predict(obs, state, episode_start, deterministic) (an SB3 model or "
                        f"policy, vinepaper.agents.load_policy(...), or vinepaper.agents.scripted.ScriptedAgent); "
                        f"got {type(policy).__name__}")


@dataclass(frozen=True)
class Drive:
    """What :func:`drive` records for one robot: every control step until it ended.

    :param states: ``(T + 1, 7)`` robot states, the initial one first.
    :param actions: ``(T, 4)`` [N m] the torques applied (:func:`vinepaper.sim.mdp.protocol_action`).
    :param rewards: ``(T,)``; ``terms``: each of :data:`vinepaper.sim.mdp.STEP_TERMS` as ``(T,)``.
    :param waypoint: ``(T,)`` the index of the waypoint active during each step.
    :param reached: ``(n_waypoints,)`` the step each waypoint was reached at (-1: never; the first is 0).
    :param end_reason: ``"goal"`` (the last waypoint), ``"step_limit"``, ``"off_map"``, ``"non_finite"``, and where
        the drive stops at the MDP's episode end (``until="episode"``) also ``"collision"`` or ``"entrapment"``.
    :param first_failure: ``(reason, step)`` of the first collision or entrapment, or ``("none", -1)``.
    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terms: dict
    waypoint: np.ndarray
    reached: np.ndarray
    end_reason: str
    first_failure: tuple

    @property
    def finished(self) -> bool:
        return self.end_reason == "goal"


def drive(policy, maps: MapStack, map_ids, chains, *, theta0=TEST_HEADING, max_steps: int | None = None,
          params: mdp.MDPParams | None = None, until: str = "route", switch_m: float | None = None,
          reset_state: bool = True, deterministic: bool = True) -> list[Drive]:
    """The one episode loop: N robots at once, robot i from ``chains[i][0]`` through ``chains[i][1:]`` ([m]) on
    map ``map_ids[i]`` of ``maps``. Every evaluation drives through it: the test protocol (:func:`rollout`, one
    robot), the periodic evaluation on the training routes, Fig. 3's rollouts and the benchmark's legs and
    controllers (:mod:`vinepaper.experiments.benchmark`, all legs at once).

    Each control step is one batched policy call (a policy with ``observe_state(state, maps, params, active)``,
    a path-conditioned agent or an agent-free controller, is shown the robots' states and which are still driving
    first), the torques made the protocol's
    (:func:`vinepaper.sim.mdp.protocol_action`), and one :func:`vinepaper.sim.mdp.transition`. On reaching the
    active waypoint the next one becomes active (``d0`` restarts from the current position) and, with
    ``reset_state``, the policy's recurrent state of that robot is reset. A robot that has ended is parked at its
    start with zero torque (its rows are ignored), so it never disturbs the others (float64 policies, rounded
    torques: ``docs/model.md#exact-evaluation``, exact for the batch a rollout is driven in).

    :param theta0: [rad] the initial heading, one for all or one per robot.
    :param until: ``"route"`` (the test protocol, ``docs/model.md#test-protocol``): collisions and entrapment are
        recorded in ``first_failure`` and the robot drives on, until its last waypoint, leaving the map, a
        non-finite state or ``max_steps`` (default :data:`TEST_MAX_STEPS`; the MDP's step limit is lifted above
        it); ``"episode"``: stop where the MDP ends an episode, its step limit included (``max_steps`` default
        ``params.max_steps``).
    :param switch_m: [m] an intermediate waypoint (not a chain's last) also counts as reached within this distance
        (None: only the MDP's acceptance radius).
    """
    _check_policy(policy)
    if until not in UNTIL:
        raise ValueError(f"unknown until={until!r}: use 'route' (the test protocol) or 'episode' (the MDP's end)")
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer)
                                  or max_steps < 1):
        raise ValueError(f"max_steps must be a whole number of steps >= 1 (or None for the default), got {max_steps!r}")
    params = params or mdp.MDPParams()
    max_steps = int(max_steps if max_steps is not None else TEST_MAX_STEPS if until == "route" else params.max_steps)
    if until == "route":
        params = replace(params, max_steps=max_steps + 1)
    chains = [np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in chains]
    n = len(chains)
    if n == 0:
        return []
    if any(len(c) < 2 for c in chains):
        raise ValueError(f"a route needs at least two waypoints, got {min(len(c) for c in chains)}")
    map_ids = np.broadcast_to(np.asarray(map_ids, dtype=np.int64), (n,))
    n_last = np.array([len(c) for c in chains])
    state = mdp.reset_state(map_ids, np.stack([c[0] for c in chains]), np.stack([c[1] for c in chains]), theta0,
                            params)
    parked = state
    obs = mdp.observe(state, maps, params)
    parked_obs = obs.copy()
    active = np.ones(n, dtype=np.int64)
    reached = [np.full(len(c), -1, dtype=np.int64) for c in chains]
    for r in reached:  # the start counts as reached at step 0
        r[0] = 0
    done = np.zeros(n, dtype=bool)
    end = np.array(["step_limit"] * n, dtype=object)
    failure = [("none", -1)] * n
    last = np.full(n, max_steps, dtype=np.int64)
    states = np.empty((max_steps + 1, n, 7))
    states[0] = state.robot
    actions = np.empty((max_steps, n, mdp.ACTION_DIM))
    rewards = np.empty((max_steps, n))
    waypoint = np.empty((max_steps, n), dtype=np.int64)
    terms: dict[str, np.ndarray] = {}
    rstate, start = None, np.ones(n, dtype=bool)
    goal_code, ends_route = mdp.GOAL, (mdp.OFF_MAP, mdp.NON_FINITE)
    sees = getattr(policy, "observe_state", None)  # agents.pathfollow.PathPolicy, planners.following.Following
    for t in range(max_steps):
        if sees is not None:
            sees(state, maps, params, ~done)
        action, rstate = policy.predict(obs, rstate, start, deterministic=deterministic)
        action = mdp.protocol_action(action, n, params)
        action[done] = 0.0
        tr = mdp.transition(state, action, maps, params)
        state, obs = tr.state, tr.obs
        states[t + 1], actions[t], rewards[t], waypoint[t] = state.robot, action, tr.reward, active
        if not terms:
            terms = {k: np.empty((max_steps, n)) for k in tr.terms}
        for k, v in tr.terms.items():
            terms[k][t] = v
        start = np.zeros(n, dtype=bool)
        reason = tr.reason
        goal = (reason == goal_code) & ~done
        if switch_m is not None:
            near = np.hypot(*(state.robot[:, :2] - state.goal).T) < switch_m
            goal |= near & (active < n_last - 1) & ~done
        newly = np.zeros(n, dtype=bool)
        if goal.any():
            for i in np.flatnonzero(goal):
                reached[i][active[i]] = t + 1
            active[goal] += 1
            newly = goal & (active == n_last)
            end[newly] = "goal"
            more = goal & ~newly
            if more.any():
                nxt = np.stack([chains[i][min(active[i], n_last[i] - 1)] for i in range(n)])
                state = mdp.set_goal(state, nxt, more)
                obs = np.where(more[:, None], mdp.observe(state, maps, params), obs)
                if reset_state:
                    start = more.copy()
        for i in np.flatnonzero((reason != mdp.NONE) & (reason != goal_code) & ~done & ~newly):
            name = mdp.REASONS[int(reason[i])]
            if name in ("collision", "entrapment") and failure[i][0] == "none":
                failure[i] = (name, t + 1)
            if until == "episode" or reason[i] in ends_route:
                end[i] = name
                newly[i] = True
        last[newly] = t + 1
        done |= newly
        if done.all():
            break
        if newly.any():  # park the ended robots where nothing can go wrong
            idx = np.flatnonzero(done)
            rows = mdp.NavState(*(getattr(parked, f)[idx] for f in mdp.NavState.__dataclass_fields__))
            state = mdp.NavState(*(getattr(state, f).copy() for f in mdp.NavState.__dataclass_fields__))
            mdp.assign(state, idx, rows)
            obs = obs.copy()
            obs[idx] = parked_obs[idx]
    out = []
    for i in range(n):
        T = int(last[i])
        out.append(Drive(states[: T + 1, i].copy(), actions[:T, i].copy(), rewards[:T, i].copy(),
                         {k: v[:T, i].copy() for k, v in terms.items()}, waypoint[:T, i].copy(), reached[i],
                         str(end[i]), failure[i]))
    return out


def rollout(policy, grid, waypoints_m, *, theta0: float = TEST_HEADING, max_steps: int | None = None,
            params: mdp.MDPParams | None = None, deterministic: bool = True, reset_state_at_waypoint: bool = True,
            until: str = "route", map_id: int = 0) -> Trace:
    """Drive ``policy`` from ``waypoints_m[0]`` through the rest of ``waypoints_m`` ``(n, 2)`` [m] on ``grid``:
    :func:`drive` for one robot, as a :class:`~vinepaper.sim.trace.Trace` with the driven path's impassability.

    :param policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)``.
    :param grid: ``(rows, cols)`` passability, a :class:`~vinepaper.sim.terrain.PassabilityMap`, or a
        :class:`~vinepaper.sim.passability.MapStack` (then ``map_id`` picks the grid).
    :param until: ``"route"`` (the test protocol) or ``"episode"`` (training's evaluation and the notebooks'
        episodes), as :func:`drive`.
    """
    _check_policy(policy)
    wps = np.asarray(waypoints_m, dtype=np.float64).reshape(-1, 2)
    if len(wps) < 2:
        raise ValueError(f"a route needs at least two waypoints, got {len(wps)}")
    if isinstance(grid, MapStack):
        maps = grid
        grid = grid.grid(map_id)
    else:
        grid = np.asarray(getattr(grid, "grid", grid))
        maps, map_id = MapStack([grid]), 0
    (d,) = drive(policy, maps, [map_id], [wps], theta0=theta0, max_steps=max_steps, params=params, until=until,
                 reset_state=reset_state_at_waypoint, deterministic=deterministic)
    imp = metrics.impassability_series(grid, d.states[:, :2])
    return Trace(d.states, d.actions, imp, d.terms["t_diff"], d.rewards, d.waypoint, d.reached, d.end_reason,
                 d.first_failure, terms=dict(d.terms))


def task_episode(policy, task: Task, rng: np.random.Generator, params: mdp.MDPParams | None = None, *,
                 deterministic: bool = True) -> tuple[Trace, tuple]:
    """One training episode: a segment, route and heading drawn from ``task`` with ``rng`` (as the env's reset
    draws them), then :func:`rollout` until the MDP ends it.

    :return: the trace and the draw ``(segment index, start [m], goal [m], heading [rad])``.
    """
    params = params or mdp.MDPParams()
    draw = task.sample(rng, params.resolution)
    k, start, goal, theta = draw
    return rollout(policy, task.maps, np.stack([start, goal]), theta0=theta, params=params, until="episode",
                   map_id=k, deterministic=deterministic), draw


def evaluate_on_routes(model, task: Task, params: mdp.MDPParams, *, episodes_per_route: int = 1,
                       seed: int = 12345) -> tuple[float, float]:
    """Deterministic success rate and mean return on every training route in both directions, with headings
    drawn from a fixed seed (the same for every evaluation): training's periodic evaluation."""
    rng = np.random.default_rng(seed)
    successes, returns = [], []
    for k, seg in enumerate(task.segments):
        for a, b in seg.routes_m:
            for start, goal in ((a, b), (b, a)):
                for _ in range(episodes_per_route):
                    theta = float(rng.uniform(-np.pi, np.pi))
                    tr = rollout(model, task.maps, np.stack([start, goal]), theta0=theta, params=params,
                                 until="episode", map_id=k)
                    successes.append(tr.success)
                    returns.append(tr.ret)
    return float(np.mean(successes)), float(np.mean(returns))


def batch_episodes(vec, policy, n_episodes: int, max_steps: int = 10**6) -> dict:
    """Run ``policy(obs) -> torques`` on every robot of the VecEnv ``vec`` until ``n_episodes`` episodes have
    ended (end-reason statistics over many robots at once).

    :return: ``{"returns": (n,), "lengths": (n,), "reasons": [str], "counts": Counter}``.
    """
    obs = vec.reset()
    ret = np.zeros(vec.num_envs)
    length = np.zeros(vec.num_envs, dtype=np.int64)
    returns, lengths, reasons = [], [], []
    for _ in range(max_steps):
        obs, r, done, infos = vec.step(policy(obs))
        ret += r
        length += 1
        for i in np.flatnonzero(done):
            returns.append(ret[i])
            lengths.append(length[i])
            reasons.append(infos[i]["end_reason"])
            ret[i], length[i] = 0.0, 0
        if len(returns) >= n_episodes:
            break
    return {"returns": np.array(returns[:n_episodes]), "lengths": np.array(lengths[:n_episodes]),
            "reasons": reasons[:n_episodes], "counts": Counter(reasons[:n_episodes])}


def evaluate_scenario(policy, scenario: Scenario, **kwargs) -> Evaluation:
    """:func:`rollout` on a test scenario and its :class:`~vinepaper.sim.metrics.RouteMetrics`."""
    trace = rollout(policy, scenario.map.grid, scenario.waypoints_m, **kwargs)
    m = metrics.route_metrics(scenario.map.grid, trace.points)
    return Evaluation(scenario.name, trace, m)


def _check_counts(**values) -> None:
    """Whole numbers where counts belong (``n_per_leg >= 1``, ``seed >= 0``, ``max_steps >= 1``), named if not."""
    low = {"n_per_leg": 1, "seed": 0, "max_steps": 1}
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low[name]:
            raise ValueError(f"{name} must be a whole number >= {low[name]}, got {v!r}")


def segment_rollouts(policy, scenario: Scenario, *, n_per_leg: int = 1, seed: int = 0,
                     max_steps: int = 1000, params: mdp.MDPParams | None = None) -> list[Trace]:
    """Fig. 3's rollouts: every leg of the scenario on its own, from its first waypoint with a heading drawn
    uniformly in [-pi, pi) (``seed`` fixes the draws), until its goal or ``max_steps``."""
    _check_counts(n_per_leg=n_per_leg, seed=seed, max_steps=max_steps)
    rng = np.random.default_rng(seed)
    wps = scenario.waypoints_m
    out = []
    for a, b in zip(wps[:-1], wps[1:], strict=True):
        for _ in range(n_per_leg):
            theta = float(rng.uniform(-math.pi, math.pi))
            out.append(rollout(policy, scenario.map.grid, np.stack([a, b]), theta0=theta, max_steps=max_steps,
                               params=params))
    return out


# -------------------------------------------------------------------------------------------- one agent
def evaluate_agent(policy, scenarios, *, n_per_leg: int = 1, seed: int = 0, **kwargs) -> dict:
    """Everything notebook 05 shows for one trained agent: :func:`evaluate_scenario` on each test scenario and
    :func:`segment_rollouts` on each (Fig. 3).

    :return: ``{"evaluations": [Evaluation], "segments": {scenario: [Trace]}}``.
    """
    _check_counts(n_per_leg=n_per_leg, seed=seed)  # before any rollout, so nothing is written on a bad value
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
        save_trace(ev.trace, trace_path(out_dir, ev.scenario))
    seg_rows = []
    for name, traces in result["segments"].items():
        for k, tr in enumerate(traces):
            save_trace(tr, segment_path(out_dir, name, k))
            seg_rows.append({"scenario": name, "leg": k, "success": tr.success, "n_steps": len(tr),
                             "path_length_m": metrics.path_length(tr.points)})
    path = out_dir / "evaluation.json"
    save_results(path, [ev.row() for ev in result["evaluations"]], segments=seg_rows, **info)
    return path


# -------------------------------------------------------------------------------------------- one run
EVALUATION_FILE = "evaluation.json"


def evaluate_run(run, algo: str, *, map_source: str = "auto", n_per_leg: int = 1, rollout_seed: int = 0,
                 device: str = "cpu", profile: str | None = None, seed: int | None = None, write: bool = True,
                 world=None) -> tuple[dict, dict]:
    """Notebook 05's evaluation of one run: its ``policy.safetensors`` (float64 inference, the same on every CPU)
    on the world's test scenarios by the test protocol, and Fig. 3's rollouts; with ``write``, saved beside the
    run (:func:`save_evaluation`) with its provenance (:func:`vinepaper.provenance.stamp`).

    :return: ``(result, info)``: :func:`evaluate_agent`'s result and what ``evaluation.json`` records besides
        its rows (``algo``, ``seed``, ``profile``, ``map``, ``protocol``, ``provenance``).
    """
    from vinepaper import paths, provenance
    from vinepaper.agents import load_policy
    from vinepaper.experiments import steps
    from vinepaper.sim.world import World

    run = Path(run)
    policy_file = run / paths.POLICY_FILE
    if not policy_file.exists():
        raise FileNotFoundError(f"{run} has no {paths.POLICY_FILE}: train it first (vinepaper train ...)")
    world = world or World(map_source)
    policy = load_policy(algo, policy_file, device=device)
    result = evaluate_agent(policy, world.tests, n_per_leg=n_per_leg, seed=rollout_seed)
    info = {"algo": algo, "seed": seed, "profile": profile, "map": world.note,
            "protocol": {"n_per_leg": n_per_leg, "rollout_seed": rollout_seed, "inference": "float64",
                         "torque_quantum": mdp.TORQUE_QUANTUM},
            "provenance": provenance.stamp(profile=profile, map_name=world.map_name, map_sha256=world.map_sha256,
                                           policy=policy_file, inputs=steps.input_hashes("evaluate", policy_file))}
    if write:
        save_evaluation(run, result, **info)
    return result, info
