"""The stored training routes and test scenarios load, validate, and reject bad waypoints by name."""

import json

import numpy as np
import pytest

from vinepaper import planners
from vinepaper.sim import metrics, scenarios
from vinepaper.sim.scenarios import ScenarioError


def test_training_segments(aerial):
    segs = scenarios.training_segments(aerial)
    assert [s.name for s in segs] == ["A", "B"]
    assert segs[0].map.shape == (121, 121) and segs[1].map.shape == (101, 101)
    assert sum(len(s.routes) for s in segs) == 5  # the paper's "five training scenarios"
    np.testing.assert_array_equal(segs[1].routes[0], [[85, 10], [69, 95]])
    np.testing.assert_allclose(segs[1].routes_m[0], [[8.5, 1.0], [6.9, 9.5]])


def test_test_scenarios_straight_lines_and_routes(aerial):
    tests = scenarios.held_out_scenarios(aerial)
    assert [t.name for t in tests] == ["1", "2"]
    for t, ref in zip(tests, (23.33, 31.72), strict=True):
        assert metrics.path_length(t.waypoints_m) == pytest.approx(ref, abs=0.005)
        assert t.straight_line_m == ref
        route = planners.plan_route(planners.weighted_astar, t.map.grid, t.waypoints)
        assert route.cells[0].tolist() == t.waypoints[0].tolist()
        assert route.cells[-1].tolist() == t.waypoints[-1].tolist()
    assert tests[0].map.shape == (101, 101) and tests[1].map.shape == (121, 121)


def _edited(tmp_path, edit):
    spec = scenarios.load_spec()
    edit(spec)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(spec))
    return path


def test_waypoint_in_obstacle_is_named(tmp_path, aerial):
    # (64, 26) on the crop the authors' scripts name is in collision (5 impassable hitbox cells)
    def edit(spec):
        spec["test_scenarios"]["1"]["corners"] = [[700, 500], [700, 600], [800, 600], [800, 500]]

    with pytest.raises(ScenarioError, match=r"scenario 1 waypoint 4 cell \(64, 26\) is in collision"):
        scenarios.held_out_scenarios(aerial, _edited(tmp_path, edit))


def test_waypoint_off_map_is_named(tmp_path, aerial):
    def edit(spec):
        spec["test_scenarios"]["2"]["waypoints"][3] = [130, 20]

    with pytest.raises(ScenarioError, match=r"scenario 2 waypoint 3 cell \(130, 20\) lies off"):
        scenarios.held_out_scenarios(aerial, _edited(tmp_path, edit))


def test_route_on_impassable_cell_is_named(tmp_path, aerial):
    seg = scenarios.training_segments(aerial)[0]
    r, c = np.argwhere(seg.map.grid == 1.0)[0]

    def edit(spec):
        spec["training_segments"]["A"]["routes"][1][1] = [int(r), int(c)]

    with pytest.raises(ScenarioError, match=rf"segment A route 1 goal cell \({r}, {c}\) is impassable"):
        scenarios.training_segments(aerial, _edited(tmp_path, edit))


def test_bad_file(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(ScenarioError, match="cannot read"):
        scenarios.load_spec(tmp_path / "x.json")


def test_synthetic_segments_are_seeded_and_connected():
    a = scenarios.synthetic_segments(seed=5)
    b = scenarios.synthetic_segments(seed=5)
    assert len(a) == 2
    for sa, sb in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.map.grid, sb.map.grid)
        np.testing.assert_array_equal(sa.routes, sb.routes)
        for start, goal in sa.routes:
            scenarios.check_cell(sa.map.grid, start, "start")
            planners.weighted_astar(sa.map.grid, start, goal)  # raises if not connected


def _spec_with(tmp_path, edit):
    import copy
    import json

    from vinepaper.sim.scenarios import SCENARIO_FILE

    spec = copy.deepcopy(json.loads(SCENARIO_FILE.read_text()))
    edit(spec)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(spec))
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda s: s["test_scenarios"]["1"].pop("waypoints"), r"test_scenarios.1: missing 'waypoints'"),
    (lambda s: s.update(training_segments=None), r"missing 'training_segments'"),
    (lambda s: s["test_scenarios"].update({"1": None}), r"test_scenarios.1: expected an object"),
    (lambda s: s["test_scenarios"]["1"].update(waypoints=[[1, 2], [3]]), r"waypoints: expected a list of integer"),
    (lambda s: s["test_scenarios"]["1"].update(waypoints=[[87, 10]]), r"at least 2 waypoints"),
    (lambda s: s["test_scenarios"]["1"].update(waypoints=[[87, 10], [87, 10]]), r"waypoints\[1\]: repeats"),
    (lambda s: s["training_segments"]["A"].update(routes=[[[10, 18], [10, 18]]]), r"routes\[0\]: start and goal"),
    (lambda s: s["training_segments"]["A"].update(corners=[[1, 2]]), r"A.corners: expected 4"),
    (lambda s: s["test_scenarios"]["2"].update(straight_line_m="far"), r"straight_line_m: expected a positive"),
])
def test_a_broken_scenario_file_names_the_key(tmp_path, edit, message):
    from vinepaper.sim.scenarios import load_spec

    with pytest.raises(ScenarioError, match=message):
        load_spec(_spec_with(tmp_path, edit))


def test_a_scenario_file_that_is_not_utf8_is_named(tmp_path):
    from vinepaper.sim.scenarios import load_spec

    (tmp_path / "s.json").write_bytes(b'{"training_segments": "\xff\xfe"}')
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_spec(tmp_path / "s.json")
    (tmp_path / "t.json").write_text("[1, 2]")
    with pytest.raises(ScenarioError, match="a JSON object at the top"):
        load_spec(tmp_path / "t.json")


@pytest.mark.parametrize("edit, message", [
    (lambda s: s["test_scenarios"]["2"].update(straight_line_m=float("inf")), "straight_line_m: expected a positive"),
    (lambda s: s["test_scenarios"]["2"].update(straight_line=99), r"unknown key\(s\) \['straight_line'\]"),
    (lambda s: s.update(resolution_m=0.5), "resolution_m is 0.5"),
    (lambda s: s.update(scenarios={}), r"unknown key\(s\) \['scenarios'\]"),
])
def test_typos_and_odd_values_in_a_scenario_file_are_named(tmp_path, edit, message):
    from vinepaper.sim.scenarios import load_spec

    with pytest.raises(ScenarioError, match=message):
        load_spec(_spec_with(tmp_path, edit))


def test_the_loaders_name_a_missing_map():
    from vinepaper.sim.scenarios import held_out_scenarios, training_segments

    for f in (held_out_scenarios, training_segments):
        with pytest.raises(TypeError, match="expected the aerial PassabilityMap"):
            f("aerial")
