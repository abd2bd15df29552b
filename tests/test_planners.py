"""Planners, route metrics and the path tracker."""

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from vinepaper import planners
from vinepaper.agents import networks
from vinepaper.planners import PlanningError, querycost, tracking
from vinepaper.sim import metrics


def brute_force(grid, start, goal, alpha=40.0):
    """Dijkstra over the explicit 8-connected graph of eq. 14 (scipy), blocked cells removed."""
    rows, cols = grid.shape
    src, dst, w = [], [], []
    for r in range(rows):
        for c in range(cols):
            if grid[r, c] >= 1:
                continue
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    nr, nc = r + dr, c + dc
                    if (dr or dc) and 0 <= nr < rows and 0 <= nc < cols and grid[nr, nc] < 1:
                        src.append(r * cols + c)
                        dst.append(nr * cols + nc)
                        w.append(math.hypot(dr, dc) + alpha * abs(grid[nr, nc] - grid[r, c]) + 1e-300)
    graph = coo_matrix((w, (src, dst)), shape=(rows * cols, rows * cols)).tocsr()
    return dijkstra(graph, indices=start[0] * cols + start[1])[goal[0] * cols + goal[1]]


@pytest.mark.parametrize("seed", range(8))
def test_astar_matches_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    grid = np.round(rng.uniform(0, 1, (14, 17)), 2)
    grid[rng.uniform(size=grid.shape) < 0.2] = 1.0
    grid[0, 0] = grid[-1, -1] = 0.0
    best = brute_force(grid, (0, 0), (13, 16))
    if not np.isfinite(best):
        with pytest.raises(PlanningError, match="no route"):
            planners.weighted_astar(grid, (0, 0), (13, 16))
        return
    for h in ("octile", "zero", "euclidean"):  # admissible: optimal
        res = planners.weighted_astar(grid, (0, 0), (13, 16), heuristic=h)
        assert res.cost == pytest.approx(best, rel=1e-9)
    paper = planners.weighted_astar(grid, (0, 0), (13, 16))  # Manhattan: a valid path, maybe not optimal
    assert paper.cost >= best - 1e-9
    cells = paper.cells
    assert tuple(cells[0]) == (0, 0) and tuple(cells[-1]) == (13, 16)
    assert (np.abs(np.diff(cells, axis=0)).max(axis=1) == 1).all()  # 8-connected steps
    assert (grid[cells[:, 0], cells[:, 1]] < 1).all()
    # the path's cost, recomputed from eq. 14, is the reported cost
    steps = np.diff(cells, axis=0)
    recomputed = np.hypot(*steps.T).sum() + 40 * np.abs(np.diff(grid[cells[:, 0], cells[:, 1]])).sum()
    assert paper.cost == pytest.approx(recomputed)


def test_weighted_astar_avoids_a_passability_step():
    grid = np.zeros((30, 30))
    grid[0:25, 15] = 0.9  # a band with a gap at rows 25-29
    res = planners.weighted_astar(grid, (5, 5), (5, 25))
    assert (grid[res.cells[:, 0], res.cells[:, 1]] == 0).all()
    assert res.cells[:, 0].max() >= 25  # it went round through the gap
    # basic A* ignores passability and goes straight across
    plain = planners.astar(grid, (5, 5), (5, 25))
    assert plain.cost == pytest.approx(20.0) and (grid[plain.cells[:, 0], plain.cells[:, 1]] > 0).any()


def test_weighted_astar_respects_walls_and_fails_cleanly():
    grid = np.zeros((20, 20))
    grid[:, 10] = 1.0
    grid[17, 10] = 0.0  # one gap
    res = planners.weighted_astar(grid, (2, 2), (2, 18))
    assert (17, 10) in {tuple(c) for c in res.cells}
    assert (grid[res.cells[:, 0], res.cells[:, 1]] < 1).all()
    grid[17, 10] = 1.0
    with pytest.raises(PlanningError, match="no route"):
        planners.weighted_astar(grid, (2, 2), (2, 18))


@pytest.mark.parametrize("name", ["weighted_astar", "chomp", "stomp"])
def test_blocked_or_outside_endpoints_are_clear_errors(name):
    grid = np.zeros((20, 20))
    grid[3, 3] = 1.0
    plan = planners.get_planner(name)
    with pytest.raises(PlanningError, match=r"start cell \(3, 3\) is blocked"):
        plan(grid, (3, 3), (10, 10))
    with pytest.raises(PlanningError, match=r"goal cell \(25, 1\) lies outside"):
        plan(grid, (1, 1), (25, 1))


def test_unknown_planner_and_short_route():
    with pytest.raises(ValueError, match="unknown planner 'rrt'"):
        planners.get_planner("rrt")
    with pytest.raises(PlanningError, match="two waypoints"):
        planners.plan_route(planners.weighted_astar, np.zeros((5, 5)), [(1, 1)])


def bump(n=60):
    r, c = np.mgrid[0:n, 0:n]
    return 0.95 * np.exp(-((r - n / 2) ** 2 + (c - n / 2) ** 2) / (2 * 6.0**2))


def test_chomp_lowers_its_objective_and_pins_endpoints():
    grid = bump()
    res = planners.chomp(grid, (30, 5), (31, 55), seed=1)
    obj = res.info["objective"]
    # at the paper's step size (0.0005) CHOMP moves the path by about a cell: a modest but real descent
    assert obj[-1] < 0.95 * obj[0]
    assert obj[-1] <= obj[:100].min()  # the descent is sustained, not an early fluke
    np.testing.assert_array_equal(res.cells[0], [30, 5])
    np.testing.assert_array_equal(res.cells[-1], [31, 55])
    assert res.cells.shape == (500, 2) and res.n_expanded == 500 * 1000
    again = planners.chomp(grid, (30, 5), (31, 55), seed=1)
    np.testing.assert_array_equal(res.cells, again.cells)  # seeded


def test_stomp_lowers_its_cost_and_pins_endpoints():
    grid = bump()
    res = planners.stomp(grid, (30, 5), (31, 55), seed=2)
    cost = res.info["cost"]
    assert cost[-1] < 0.8 * cost[0]
    assert res.cost == pytest.approx(planners.stomp_cost(grid, res.cells))
    np.testing.assert_array_equal(res.cells[[0, -1]], [[30, 5], [31, 55]])
    assert res.n_expanded == 300 * 20 * 200
    np.testing.assert_array_equal(res.cells, planners.stomp(grid, (30, 5), (31, 55), seed=2).cells)


def test_straight_line_lengths_of_the_test_scenarios():
    from vinepaper.sim import scenarios

    spec = scenarios.load_spec()["test_scenarios"]
    grid = np.zeros((121, 121))
    for name, ref in (("1", 23.33), ("2", 31.72)):
        res = planners.plan_route(planners.straight_line, grid, spec[name]["waypoints"])
        assert metrics.path_length(res.points) == pytest.approx(ref, abs=0.005)


# -------------------------------------------------------------------------------------------- metrics
def test_path_length_by_hand():
    assert metrics.path_length([[0, 0], [3, 4], [3, 10]]) == pytest.approx(11.0)
    assert metrics.path_length([[1, 1]]) == 0.0
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        metrics.path_length([1, 2, 3])


def test_impassability_by_hand():
    grid = np.zeros((30, 30))
    grid[8, 8:13] = 1.0  # 5 of the 25 cells around (10, 10)
    grid[12, 12] = 0.5
    grid[11, 11] = 0.3
    p = np.array([[1.0, 1.0]])  # cell (10, 10)
    assert metrics.impassability_series(grid, p)[0] == pytest.approx(100 * 5.8 / 25)
    assert metrics.impassability_series(grid, p, threshold=0.8)[0] == pytest.approx(100 * 5 / 25)
    assert metrics.impassability_series(grid, p, window=3)[0] == pytest.approx(100 * 0.3 / 9)
    corner = metrics.impassability_series(grid, np.array([[0.0, 0.0]]))[0]
    assert corner == pytest.approx(100 * 16 / 25)  # off-map cells count as 1
    m = metrics.route_metrics(grid, np.array([[1.0, 1.0], [2.0, 2.0], [2.0, 2.5]]))
    assert m.path_length_m == pytest.approx(math.sqrt(2) + 0.5)
    assert m.max_impassability_pct == pytest.approx(23.2) and m.n_steps == 2 and m.collision_steps == 1
    assert m.avg_impassability_pct == pytest.approx(23.2 / 3)
    with pytest.raises(ValueError, match="odd"):
        metrics.impassability_series(grid, p, window=4)


# --------------------------------------------------------------------------------------------- tracker
def test_tracker_follows_a_straight_line():
    path = np.stack([np.linspace(0, 10, 40), np.zeros(40)], axis=1)
    res = tracking.track_path(path, start_theta=math.pi / 2)  # it must first turn a quarter round
    assert res.reached and res.n_steps < 200
    assert res.cross_track.max() < 0.15  # stated tolerance: 0.15 m
    assert np.hypot(*(res.points[-1] - path[-1])) < 0.3


def test_tracker_follows_a_curve():
    th = np.linspace(0, math.pi, 200)
    path = np.stack([3 * np.sin(th), 3 * (1 - np.cos(th))], axis=1)  # half circle, radius 3 m
    res = tracking.track_path(path, start_theta=0.0)
    assert res.reached
    assert res.cross_track.max() < 0.1  # stated tolerance: 0.1 m
    assert np.abs(res.torques).max() <= 10.0


def test_tracker_slows_on_rough_ground():
    path = np.stack([np.linspace(0.5, 5.5, 40), np.full(40, 1.5)], axis=1)
    free = tracking.track_path(path, start_theta=0.0, grid=np.zeros((80, 40)))
    rough = tracking.track_path(path, start_theta=0.0, grid=np.full((80, 40), 0.6))
    assert rough.states[:, 3].max() < 0.85 < free.states[:, 3].max()  # v_safe = 2 (1 - 0.6) = 0.8 m/s


# ------------------------------------------------------------------------------------------ query cost
def test_query_cost_study_on_a_small_map():
    rng = np.random.default_rng(0)
    grid = np.clip(rng.uniform(0, 0.5, (200, 200)), 0, 1)
    routes = querycost.straight_routes(grid, (4, 8), leg_m=4.0, seed=0)
    assert [len(w) for w in routes.values()] == [2, 3]
    for length, wps in routes.items():
        assert metrics.path_length(wps * 0.1) == pytest.approx(length, abs=2.5)
    rows = querycost.query_cost(grid, routes[8.0], chomp={"n_iter": 20}, stomp={"n_iter": 5})
    assert [r["planner"] for r in rows] == ["weighted_astar", "chomp", "stomp"]
    assert rows[1]["evaluations"] == 2 * 500 * 20 and all(r["ok"] for r in rows)
    rep = querycost.replanning_cost(grid, routes[8.0], planners=("weighted_astar",))
    assert rep[0]["ok"] and 1 <= rep[0]["legs_replanned"] <= 2
    assert networks.policy_step_cost(repeats=20) > 0


def test_save_table_writes_csv_and_markdown(tmp_path):
    import pandas as pd

    from vinepaper.analysis.tables import save_table

    df = pd.DataFrame({"planner": ["a", "b"], "x": [1.234, float("nan")]})
    csv, md = save_table(df, "t", tmp_path, note="note line")
    assert pd.read_csv(csv)["x"].iloc[0] == 1.234
    text = md.read_text()
    assert text.startswith("note line") and "| a | 1.23 |" in text and "| b |  |" in text


def test_mppi_improves_its_own_cost_over_iterations_and_drives_a_path_around_a_block():
    import math

    from vinepaper.experiments.baselines import follow_paths
    from vinepaper.planners import weighted_astar
    from vinepaper.planners.mppi import MPPIParams, ground_maps, mppi_step, mppi_update
    from vinepaper.planners.tracking import _resample, distance_to_polyline
    from vinepaper.sim import metrics
    from vinepaper.sim.robot import RobotParams

    grid = np.zeros((80, 80))
    grid[30:40, 20:45] = 1.0  # a block the straight line would cross
    path = weighted_astar(grid, (10, 10), (70, 70)).points
    maps = ground_maps(grid, _resample(path, 0.05))
    rng = np.random.default_rng(0)
    state = np.array([path[0, 0], path[0, 1], math.pi / 2, 0, 0, 0, 0])
    nominal, costs = np.zeros((20, 4)), []
    for _ in range(6):
        nominal, c = mppi_update(state, nominal, maps, MPPIParams(), RobotParams(), rng)
        costs.append(c)
    assert costs[-1] < costs[0] - 20 and np.abs(nominal).max() <= 10.0  # the plan gets better, within the limit

    def mppi(path_m, g, params):
        return mppi_step(path_m, g, MPPIParams(samples=64), params.robot, params.dt)

    (run,), following = follow_paths(mppi, [path], grid)  # through the episode loop, by the test protocol
    m = metrics.route_metrics(grid, run.states[:, :2])
    assert run.finished and run.end_reason == "goal" and m.collision_steps == 0
    assert distance_to_polyline(run.states[:, :2], path).max() < 0.6
    assert np.abs(run.actions).max() <= 10.0 and len(run.actions) < 300 and following.seconds[0] > 0
    (again,), _ = follow_paths(mppi, [path], grid)
    np.testing.assert_array_equal(run.states, again.states)  # seeded: the same run twice
    with pytest.raises(ValueError, match="temperature"):
        MPPIParams(temperature=0.0)
    with pytest.raises(ValueError, match="one chain of waypoints per path"):
        follow_paths(mppi, [path, path], grid, [path[[0, -1]]])


def test_ground_maps_by_hand():
    from vinepaper.planners.mppi import ground_maps
    from vinepaper.planners.tracking import _resample

    grid = np.zeros((10, 10))
    grid[0:3, 0:2] = 1.0  # six cells at 1.0 in the corner
    m = ground_maps(grid, _resample(np.array([[0.0, 0.5], [0.9, 0.5]]), 0.05))  # as mppi_step gives it
    # the corner cell's 5 x 5 hitbox: 16 cells off the grid (impassable) and the 6 at 1.0 in the grid
    assert m.t_diff[0, 0] == pytest.approx((16 + 6) / 25) and m.collision[0, 0]
    assert m.t_diff[9, 9] == pytest.approx(16 / 25) and not m.collision[5, 5]
    assert m.arc[0, 5] == 0.0 and m.arc[9, 5] == pytest.approx(0.9) and m.deviation[9, 5] == pytest.approx(0.0)
    assert m.deviation[5, 0] == pytest.approx(0.5)


def test_mppi_heading_term_points_along_the_path_ahead_by_hand():
    import math

    from vinepaper.planners.mppi import MPPIParams, ground_maps, rollout_cost
    from vinepaper.planners.tracking import _resample
    from vinepaper.sim.robot import RobotParams

    grid = np.zeros((40, 40))
    path = _resample(np.array([[0.5, 1.0], [3.5, 1.0]]), 0.05)  # along +x (rows), at y = 1 m
    maps = ground_maps(grid, path, lookahead=1.0)
    r, c, _ = maps.cells(np.array([0.5, 2.0]))  # 1 m beside the path's start: the point 1 m along it is at (1.5, 1)
    assert maps.ahead[r, c] == pytest.approx(math.atan2(1.0 - 2.0, 1.5 - 0.5))  # -45 degrees
    r, c, _ = maps.cells(np.array([3.4, 1.0]))  # near the end: the end itself, straight ahead
    assert maps.ahead[r, c] == pytest.approx(0.0, abs=1e-9)
    # standing still, heading along the path costs nothing for the heading; heading against it 2 w_heading per step
    mp = MPPIParams(horizon=4, **{k: 0.0 for k in ("w_progress", "w_deviation", "w_impassability", "w_collision",
                                                  "w_speed", "w_effort", "w_goal")}, w_heading=3.0)
    states = np.array([[1.0, 1.0, 0.0, 0, 0, 0, 0], [1.0, 1.0, math.pi, 0, 0, 0, 0]])
    cost = rollout_cost(states, np.zeros((2, 4, 4)), maps, mp, RobotParams())
    np.testing.assert_allclose(cost, [0.0, 4 * 2 * 3.0], atol=1e-9)
