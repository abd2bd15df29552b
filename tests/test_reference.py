"""The batched MDP agrees with an independent per-robot scalar implementation (vinepaper.reference)."""

import numpy as np

from vinepaper import mdp
from vinepaper.reference import reference_step
from vinepaper.terrain import MapStack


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
