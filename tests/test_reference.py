"""The batched MDP agrees with an independent per-robot scalar implementation (vinepaper.sim.reference)."""

import numpy as np
import pytest

from vinepaper.sim import mdp
from vinepaper.sim.reference import reference_step
from vinepaper.sim.terrain import MapStack


def test_batched_transition_matches_the_scalar_reference():
    rng = np.random.default_rng(3)
    grid = np.floor(rng.uniform(0, 1.3, (70, 90)).clip(0, 1) * 255 + 0.5) / 255
    grid[30:40, 30:40] = 1.0
    maps = MapStack([grid.astype(np.float32)])
    glist = maps.stack[0, MapStack.PAD : MapStack.PAD + 70, MapStack.PAD : MapStack.PAD + 90].tolist()
    n = 40
    state = mdp.reset_state(np.zeros(n, int), rng.uniform(0, 8, (n, 2)), rng.uniform(0, 8, (n, 2)),
                            rng.uniform(-3, 3, n))
    seen = set()
    for _ in range(30):
        action = rng.uniform(-12, 12, (n, 4))
        slot = (state.t + 1) % mdp.MDPParams().entrapment_window
        past = state.history[np.arange(n), slot]
        tr = mdp.transition(state, action, maps)
        for i in range(n):
            robot, obs, reward, reason, terms = reference_step(
                state.robot[i].tolist(), action[i].tolist(), tuple(state.goal[i]), float(state.d_prev[i]),
                int(state.t[i]), tuple(past[i]), glist)
            np.testing.assert_allclose(tr.state.robot[i], robot, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(tr.obs[i, 7:], obs[7:])
            np.testing.assert_allclose(tr.obs[i, [0, 1, 2, 3, 5, 6]], [obs[k] for k in (0, 1, 2, 3, 5, 6)],
                                       rtol=1e-5, atol=1e-6)
            assert mdp.REASONS[tr.reason[i]] == reason
            assert abs(tr.reward[i] - reward) < 1e-6 * max(1.0, abs(reward))
            seen.add(reason)
        state = tr.state
    assert {"none", "collision"} <= seen


def test_array_scan_astar_agrees_with_the_heap():
    from vinepaper.planners import weighted_astar
    from vinepaper.planners.reference import astar_array_scan

    rng = np.random.default_rng(0)
    grid = np.round(rng.uniform(0, 1, (25, 30)), 2)
    grid[rng.uniform(size=grid.shape) < 0.15] = 1.0
    grid[0, 0] = grid[-1, -1] = 0.0
    cost, _ = astar_array_scan(grid, (0, 0), (24, 29))
    # both use the Manhattan heuristic; ties may break differently, so compare with the admissible optimum
    best = weighted_astar(grid, (0, 0), (24, 29), heuristic="zero").cost
    assert cost >= best - 1e-9 and cost == pytest.approx(weighted_astar(grid, (0, 0), (24, 29)).cost, rel=0.05)


def test_loop_references_match_the_vectorised_planners_in_spirit():
    from vinepaper.planners import chomp, chomp_objective
    from vinepaper.planners.reference import chomp_loops

    r, c = np.mgrid[0:40, 0:40]
    grid = 0.9 * np.exp(-((r - 20) ** 2 + (c - 20) ** 2) / 50.0)
    fast = chomp(grid, (20, 2), (21, 37), n_iter=50)
    slow = np.array(chomp_loops(grid.tolist(), (20, 2), (21, 37), n_iter=50))
    # no cell reaches 1.0 here, so there are no random kicks and both follow the same deterministic descent
    np.testing.assert_allclose(fast.cells, slow, atol=1e-9)
    assert chomp_objective(grid, slow) == pytest.approx(fast.cost)
