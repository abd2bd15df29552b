"""The scenario benchmark: regenerated bit for bit, split masks, waypoint rules, the batched leg protocol, the
hybrid controller and the legs-finished statistics (issue 14)."""

import json
import math

import numpy as np
import pytest

from vinepaper import planners
from vinepaper.agents.scripted import ScriptedAgent
from vinepaper.analysis import benchmarkclaims
from vinepaper.analysis import generalisation as gen
from vinepaper.experiments import benchmark as eb
from vinepaper.experiments import benchmarkrun
from vinepaper.experiments.evaluation import rollout
from vinepaper.sim import benchmark as bm
from vinepaper.sim import split as sp
from vinepaper.sim.scenarios import ScenarioError, held_out_scenarios, training_segments
from vinepaper.sim.tasks import training_pool
from vinepaper.sim.terrain import synthetic_vineyard

SPEC = bm.read_spec()


def _box_in(mask, box) -> bool:
    r0, c0, r1, c1 = box
    return bool(mask[r0:r1, c0:c1].all())


def test_benchmark_file_regenerates(aerial):
    """The committed file is exactly what the documented, seeded procedure writes."""
    assert bm.dumps(bm.generate(aerial, seed=SPEC["seed"])) == bm.BENCHMARK_FILE.read_text()


def test_synthetic_part_regenerates_without_the_map():
    assert bm.generate(None)["synthetic"] == SPEC["synthetic"]


def test_sizes_and_counts():
    assert len(SPEC["aerial"]) >= 24 and len(SPEC["synthetic"]) >= 24
    sizes = {e["corners"][2][0] - e["corners"][0][0] + 1 for e in SPEC["aerial"].values()}
    assert sizes == {101, 121}
    assert {e["shape"][0] for e in SPEC["synthetic"].values()} == {101, 121}
    params = [e["generator"] for e in SPEC["synthetic"].values()]
    for key in ("row_spacing", "angle_deg", "gap_fraction", "n_trees", "texture"):  # the generator is spanned
        vals = [p[key] for p in params]
        assert len(set(vals)) > 5, key


def test_split_masks_keep_training_and_held_out_apart(aerial):
    split = sp.Split(**SPEC["split"])
    train = split.training(aerial.shape)
    boxes = sp.paper_boxes()
    assert _box_in(train, boxes["A"]) and _box_in(train, boxes["B"])
    assert not train[boxes["test1"][0]:boxes["test1"][2], boxes["test1"][1]:boxes["test1"][3]].any()
    assert not train[boxes["test2"][0]:boxes["test2"][2], boxes["test2"][1]:boxes["test2"][3]].any()
    for name, e in SPEC["aerial"].items():
        box = sp.crop_box(e["corners"])
        assert not train[box[0]:box[2], box[1]:box[3]].any(), name
        assert e["overlap_cells"]["test1"] == e["overlap_cells"]["test2"] == 0
        assert e["overlap_cells"]["training_region"] == 0
        assert sp.overlap_cells(box, boxes["test1"]) == sp.overlap_cells(box, boxes["test2"]) == 0


def test_general_training_pool_never_sees_a_held_out_cell(aerial):
    """The general profile's aerial crops lie wholly in the training region; its synthetic vineyards are not
    the benchmark's."""
    from vinepaper.sim.env import make_task

    task = make_task(aerial, kind="general")
    train = sp.Split(**SPEC["split"]).training(aerial.shape)
    aerial_segs = [s for s in task.segments if s.corners is not None]
    assert len(aerial_segs) == 40 and len(task.segments) == 64
    for s in aerial_segs:
        assert _box_in(train, sp.crop_box(s.corners)), s.name
    bench = {bm.synthetic_map(e).grid.tobytes() for e in SPEC["synthetic"].values()}
    assert not any(s.map.grid.tobytes() in bench for s in task.segments if s.corners is None)
    for s in task.segments:  # routes by the benchmark's rule: 3-10 m
        d = np.hypot(*(s.routes[:, 1] - s.routes[:, 0]).T) * 0.1
        assert (d >= 3.0).all() and (d <= 10.0).all()


def test_waypoints_follow_the_rules(aerial):
    scenarios = bm.load_benchmark(aerial)
    for sc in scenarios:
        wps = sc.waypoints
        assert sc.n_legs >= 4
        free = {tuple(c) for c in bm.free_cells(sc.map.grid)}
        assert all(tuple(w) in free for w in wps), sc.name
        legs = np.hypot(*np.diff(wps, axis=0).T) * 0.1
        assert (legs >= 3.0).all() and (legs <= 10.0).all(), sc.name
        for a, b in zip(wps[:-1], wps[1:], strict=True):  # "reachable by weighted A*", planned for real
            planners.weighted_astar(sc.map.grid, tuple(a), tuple(b))
        if sc.row_angle_deg is not None:
            assert {"along", "cross"} <= set(sc.leg_kinds), sc.name
            assert list(sc.leg_kinds) == [bm.leg_kind(a, b, sc.row_angle_deg)
                                          for a, b in zip(wps[:-1], wps[1:], strict=True)]


def test_row_orientation_recovers_a_synthetic_vineyards_rows():
    for angle in (0.0, 35.0, 90.0, 140.0):
        m = synthetic_vineyard((121, 121), seed=3, angle_deg=angle, n_trees=0, gap_fraction=0.0)
        est, coherence = bm.row_orientation(m.grid)
        a = math.radians(angle)
        truth = math.degrees(math.atan2(math.cos(a), math.sin(a))) % 180.0
        err = abs(est - truth) % 180.0
        assert min(err, 180 - err) < 4.0, (angle, est, truth)
        assert coherence > 0.5
    flat = np.zeros((101, 101))
    assert bm.row_orientation(flat)[1] == 0.0


def test_load_benchmark_errors_name_the_fix(tmp_path):
    with pytest.raises(ScenarioError, match="kinds=\\('synthetic',\\)"):
        bm.load_benchmark(None)
    with pytest.raises(ValueError, match="unknown benchmark kind"):
        bm.load_benchmark(None, kinds=("forest",))
    bad = tmp_path / "b.json"
    bad.write_text(json.dumps({"format": 99}))
    with pytest.raises(ScenarioError, match="regenerate it"):
        bm.load_benchmark(None, kinds=("synthetic",), path=bad)
    moved = json.loads(bm.BENCHMARK_FILE.read_text())
    first = next(iter(moved["synthetic"].values()))
    first["waypoints"][1] = [0, 0]  # on the crop's edge, off the free cells: the loader names it
    bad.write_text(json.dumps(moved))
    with pytest.raises(ScenarioError, match="synthetic-01 waypoint 1"):
        bm.load_benchmark(None, kinds=("synthetic",), path=bad)


# ---------------------------------------------------------------------------------------- leg protocol
@pytest.fixture(scope="module")
def synthetic():
    return bm.load_benchmark(kinds=("synthetic",))


def test_batched_legs_equal_single_rollouts(synthetic):
    """One batched step for every leg gives exactly the test protocol's single-robot rollouts."""
    agent = ScriptedAgent()
    scen = synthetic[:4]
    runs = eb.run_legs(agent, scen, "raw", max_steps=400)
    assert len(runs) == sum(s.n_legs for s in scen)
    by = {s.name: s for s in scen}
    for r in runs:
        sc = by[r.scenario]
        tr = rollout(agent, sc.map.grid, sc.waypoints_m[r.leg:r.leg + 2], max_steps=400)
        np.testing.assert_array_equal(r.points, tr.points)
        assert r.finished == tr.success
        assert r.end_reason == tr.end_reason


def test_thin_path_spacing():
    path = np.stack([np.linspace(0, 10, 101), np.zeros(101)], axis=1)
    wps = eb.thin_path(path, 3.0)
    np.testing.assert_allclose(wps[:, 0], [3.0, 6.0, 10.0])
    np.testing.assert_allclose(eb.thin_path(path[:11], 3.0), [[1.0, 0.0]])  # shorter than 1.5 k: its end
    with pytest.raises(ValueError, match="positive spacing"):
        eb.thin_path(path, 0.0)


def test_hybrid_drives_through_the_thinned_plan(synthetic):
    agent = ScriptedAgent()
    sc = synthetic[:2]
    hyb = eb.run_legs(agent, sc, "hybrid", k_m=1.0, max_steps=600)
    raw = eb.run_legs(agent, sc, "raw", max_steps=600)
    for h, r in zip(hyb, raw, strict=True):
        assert h.n_waypoints > 2 and r.n_waypoints == 2
        assert h.plan_ms > 0
        if h.finished:
            goal = sc[[s.name for s in sc].index(h.scenario)].waypoints_m[h.leg + 1]
            assert np.hypot(*(h.points[-1] - goal)) <= 0.3 + 1e-9
    # planning around the rows finishes at least as many legs as driving straight at the goal
    assert sum(h.finished for h in hyb) >= sum(r.finished for r in raw)


def test_tracker_finishes_the_benchmark_legs(synthetic):
    runs = eb.run_legs(None, synthetic[:3], "tracker")
    assert all(r.finished for r in runs)


def test_rows_and_tables(synthetic):
    agent = ScriptedAgent()
    rows = eb.benchmark_policy(agent, synthetic[:3], controllers=("raw", "hybrid"), k_sweep=(2.0, 4.0),
                               max_steps=300)
    legs = sum(s.n_legs for s in synthetic[:3])
    assert len(rows) == 3 * legs
    assert set(eb.LEG_COLUMNS) <= set(rows[0])
    import pandas as pd

    table = gen.scenario_table(pd.DataFrame(rows))
    assert len(table) == 3 * 3
    assert (table["success"] == (table["legs_finished"] == table["legs"])).all()
    assert all((r["failure"] == "") == r["finished"] for r in rows)
    plan = eb.planner_rows(synthetic[:3])
    assert {p["planner"] for p in plan} == {"weighted_astar", "straight_line"} and all(p["ok"] for p in plan)


def test_failure_modes():
    grid = np.zeros((50, 50))
    still = np.full((300, 2), 2.5)
    spin = eb.LegRun("s", 0, still, np.linspace(0, 30, 300), False, "step_limit", 2)
    assert eb.failure_mode(spin, grid) == "spinning"
    assert eb.failure_mode(eb.LegRun("s", 0, still, np.zeros(300), False, "step_limit", 2), grid) == "stalled"
    assert eb.failure_mode(eb.LegRun("s", 0, still, np.zeros(300), False, "off_map", 2), grid) == "left the crop"
    walls = np.ones((50, 50))
    assert eb.failure_mode(eb.LegRun("s", 0, still, np.zeros(300), False, "step_limit", 2), walls) == "pinned"
    moving = np.stack([np.linspace(0.5, 4.5, 300), np.full(300, 2.5)], axis=1)
    assert eb.failure_mode(eb.LegRun("s", 0, moving, np.zeros(300), False, "step_limit", 2), grid) == "wandering"
    assert eb.failure_mode(eb.LegRun("s", 0, moving, np.zeros(300), True, "goal", 2), grid) == ""


def test_legs_finished_interval():
    rng = np.random.default_rng(0)
    rows = [{"seed": s, "scenario": f"sc{k}", "finished": bool(rng.random() < 0.7)} for s in range(5)
            for k in range(20) for _ in range(5)]
    point, lo, hi = gen.legs_finished_ci(rows, reps=500)
    assert lo < point < hi and 55 < point < 85
    assert gen.legs_finished_ci(rows, reps=500) == (point, lo, hi)  # seeded
    full = [dict(r, finished=True) for r in rows]
    assert gen.legs_finished_ci(full, reps=200) == (100.0, 100.0, 100.0)


def test_general_profile_and_task_kind_are_checked():
    from vinepaper.config import ConfigError
    from vinepaper.profiles import load_profile
    from vinepaper.sim.env import make_task

    assert load_profile("general").task == "general"
    assert load_profile("quick").task == "paper"
    with pytest.raises(ValueError, match="unknown task kind"):
        make_task("synthetic", kind="forest")
    task = make_task("synthetic", kind="general")
    assert task.name == "general(synthetic, seed=0)" and len(task.segments) == 24
    with pytest.raises(ConfigError):
        from vinepaper.profiles import Profile

        Profile("x", (0,), 1, 1, {}, task="forest")


def test_paper_segments_unchanged_by_the_split(aerial):
    """The split is drawn around the paper's crops; they load as before."""
    assert [s.name for s in training_segments(aerial)] == ["A", "B"]
    assert [s.name for s in held_out_scenarios(aerial)] == ["1", "2"]


def test_hybrid_switch_radius_only_guides(synthetic):
    """Intermediate waypoints count within switch_m; the leg's goal still needs the MDP's 0.3 m; a raw leg is
    unaffected by switch_m."""
    agent = ScriptedAgent()
    sc = synthetic[:2]
    wide = eb.run_legs(agent, sc, "hybrid", k_m=1.0, switch_m=1.0, max_steps=600)
    for r in wide:
        if r.finished:
            goal = sc[[s.name for s in sc].index(r.scenario)].waypoints_m[r.leg + 1]
            assert np.hypot(*(r.points[-1] - goal)) <= 0.3 + 1e-9
    raw_a = eb.run_legs(agent, sc, "raw", switch_m=None, max_steps=300)
    raw_b = eb.run_legs(agent, sc, "raw", switch_m=5.0, max_steps=300)
    assert all(np.array_equal(a.points, b.points) for a, b in zip(raw_a, raw_b, strict=True))
    narrow = eb.run_legs(agent, sc, "hybrid", k_m=1.0, switch_m=None, max_steps=600)
    assert sum(len(r.points) for r in wide) <= sum(len(r.points) for r in narrow)  # no circling back


def test_spinning_counts_turns_not_heading_wraps():
    """A robot standing still facing -x jitters across the +-pi wrap: that is not a spin."""
    grid = np.zeros((50, 50))
    still = np.full((300, 2), 2.5)
    jitter = np.where(np.arange(300) % 2 == 0, math.pi - 0.01, -math.pi + 0.01)
    assert eb.failure_mode(eb.LegRun("s", 0, still, jitter, False, "step_limit", 2), grid) == "stalled"


def test_hybrid_resets_the_recurrent_state_at_each_intermediate_waypoint(synthetic):
    sc = synthetic[:2]
    agent = ScriptedAgent()
    runs = eb.run_legs(agent, sc, "hybrid", k_m=1.5, max_steps=1500)
    assert all(r.finished for r in runs)
    assert agent.resets == sum(r.n_waypoints - 1 for r in runs)  # the first step, then each switch
    agent = ScriptedAgent()
    runs = eb.run_legs(agent, sc, "hybrid", k_m=1.5, max_steps=1500, reset_state=False)
    assert agent.resets == len(runs)


def test_collect_drives_again_what_another_map_or_benchmark_drove(tmp_path, monkeypatch):
    import pandas as pd

    run = tmp_path / "ppo-seed0"
    run.mkdir()
    calls = []

    def fake_run(run_dir, algo, **kw):
        calls.append(kw["write"])
        return pd.DataFrame([{"algo": algo, "map": "synthetic", "bench_id": eb.bench_id(), "finished": True}])

    monkeypatch.setattr(benchmarkrun, "benchmark_run", fake_run)
    fresh = pd.DataFrame([{"algo": "ppo", "map": "synthetic", "bench_id": eb.bench_id(), "finished": False}])
    fresh.to_csv(run / eb.RESULT_FILE, index=False)
    out = benchmarkrun.collect(tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic")
    assert calls == [] and not out["finished"].iloc[0]  # current: read as it is
    fresh.assign(bench_id="0123456789ab").to_csv(run / eb.RESULT_FILE, index=False)
    out = benchmarkrun.collect(tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic")
    assert calls == [True] and out["finished"].iloc[0]  # stale: driven again (and written: not committed)
    with pytest.raises(FileNotFoundError, match="vinepaper benchmark --algo ppo --seed 0"):
        benchmarkrun.collect(tmp_path, {"ppo": [0]}, profile="smoke", map_source="synthetic", compute_missing=False)


def test_findings_without_the_aerial_benchmark_are_not_judged():
    import pandas as pd

    rows = [{"profile": p, "algo": "ppo", "controller": "raw", "k_m": float("nan"), "kind": k, "seed": 0,
             "scenario": f"{k}-{i}", "finished": True, "path_length_m": 1.0, "avg_impassability_pct": 1.0,
             "max_impassability_pct": 1.0, "n_steps": 10, "collision_steps": 0, "plan_ms": 0.0, "inference_ms": 1.0}
            for p in ("quick", "general") for k in ("synthetic", "test") for i in range(3)]
    legs = pd.DataFrame(rows)
    finished = gen.legs_finished_table(legs, reps=50)
    claims = benchmarkclaims.findings(finished, gen.controller_table(legs), gen.per_seed_table(legs))
    assert [c.holds for c in claims[:2]] == [None, None]
    assert claims[2].holds is True  # the tests are there: judged


def test_the_split_refuses_another_map():
    from vinepaper.sim.terrain import PassabilityMap

    crop = PassabilityMap(np.zeros((300, 300), dtype=np.float32), 0.1, "crop")
    with pytest.raises(ScenarioError, match="whole 882 x 1600 aerial map"):
        bm.generate_aerial(crop)
    with pytest.raises(ScenarioError, match="whole 882 x 1600 aerial map"):
        training_pool(crop)


def test_cli_benchmark_names_the_fix(capsys, tmp_path, monkeypatch):
    from vinepaper import paths
    from vinepaper.experiments.cli import main

    monkeypatch.setattr(paths, "RUNS", tmp_path)  # no run there; the committed quick PPO seed 0 is in pretrained/
    assert main(["benchmark", "--algo", "ppo", "--seed", "0", "--profile", "quick", "--map", "synthetic"]) == 2
    err = capsys.readouterr().err
    assert "has no policy.safetensors" in err and "--runs-dir" in err and "pretrained" in err
    assert main(["benchmark", "--algo", "ppo", "--seed", "0", "--profile", "quik"]) == 2
    assert "Did you mean 'quick'" in capsys.readouterr().err


def test_the_validation_scenarios_share_no_cell_with_the_benchmark_the_tests_or_any_training_crop(aerial_path):
    from vinepaper.sim import benchmark as sb
    from vinepaper.sim.terrain import load_passability
    from vinepaper.sim.validation import excluded_mask, validation_scenarios

    aerial = load_passability(aerial_path)
    pool = training_pool(aerial, n_synthetic=0)
    val = validation_scenarios(aerial, pool=pool)
    kinds = [s.kind for s in val]
    assert kinds.count("aerial") == 2 and kinds.count("synthetic") == 16
    blocked = excluded_mask(aerial, pool=pool)
    train = sp.Split().training(aerial.shape)
    bench = [e for e in sb.read_spec()["aerial"].values()]
    taken = np.zeros(aerial.shape, dtype=bool)
    for s in val:
        assert s.n_legs >= sb.N_LEGS[0] and s.choice == "validation"
        if s.kind != "aerial":
            continue
        mine = sp.box_mask(aerial.shape, sp.crop_box(s.corners))
        assert not (mine & blocked).any() and (mine <= train).all() and not (mine & taken).any(), s.name
        for e in bench:  # no benchmark crop, and no crop of the general pool, shares a cell
            assert not sp.overlap_cells(sp.crop_box(s.corners), sp.crop_box(e["corners"])), s.name
        for seg in pool:
            assert not sp.overlap_cells(sp.crop_box(s.corners), sp.crop_box(seg.corners)), (s.name, seg.name)
        for box in sp.paper_boxes().values():
            assert not sp.overlap_cells(sp.crop_box(s.corners), box), s.name
        taken |= mine
    again = validation_scenarios(aerial, pool=pool)
    assert [(s.name, s.waypoints.tolist()) for s in again] == [(s.name, s.waypoints.tolist()) for s in val]
    bench_seeds = {e["map_seed"] for e in sb.read_spec()["synthetic"].values()}
    val_seeds = {s.generator["map_seed"] for s in val if s.kind == "synthetic"}
    assert len(val_seeds) == 16 and not bench_seeds & val_seeds


def test_an_alternative_crop_is_the_box_it_was_checked_as(aerial_path):
    """Each alternative crop's grid is exactly the aerial cells of the 0-based box its name gives, inside the
    held-out region, clear of segments A and B (corners are 1-based: an off-by-one would shift it up-left)."""
    from vinepaper.sim.crops import alternative_crops
    from vinepaper.sim.scenarios import held_out_scenarios
    from vinepaper.sim.terrain import load_passability

    aerial = load_passability(aerial_path)
    test1 = held_out_scenarios(aerial)[0]
    held = sp.Split().held_out(aerial.shape)
    for c in alternative_crops(aerial, test1, n=5):
        r0, c0 = (int(v) for v in c.name.split("@")[1].split("-"))
        h, w = c.map.grid.shape
        assert sp.crop_box(c.corners) == (r0, c0, r0 + h, c0 + w), c.name
        np.testing.assert_array_equal(c.map.grid, aerial.grid[r0:r0 + h, c0:c0 + w])
        assert held[r0:r0 + h, c0:c0 + w].all()
        assert not any(sp.overlap_cells((r0, c0, r0 + h, c0 + w), sp.paper_boxes()[k]) for k in ("A", "B"))


def test_a_registered_controller_and_scenario_set_appear_in_the_benchmark_tables(synthetic, monkeypatch):
    """Extension by registration: a dummy agent-free controller and a dummy scenario set, registered and nothing
    else, are driven by the benchmark and found in its leg tables; the benchmark's id names the set."""
    from types import SimpleNamespace

    from vinepaper.experiments import controllers, scenariosets

    base_id = eb.bench_id()
    monkeypatch.setattr(scenariosets, "SCENARIO_SETS", {})  # only the dummy set: a quick table
    monkeypatch.setattr(controllers, "CONTROLLERS", {"tracker": controllers.CONTROLLERS["tracker"]})

    def stand_still(path_m, grid, params):  # never moves: no leg finished
        return lambda robot_state: np.zeros(4)

    controllers.register_controller("stand_still", stand_still)
    assert eb.bench_id() == base_id  # an agent's legs do not depend on which controllers there are
    scenariosets.register_scenario_set("tiny", lambda world: [
        *(bm.BenchmarkScenario(s.name, s.map, s.corners, s.waypoints, s.straight_line_m, s.choice, kind="tiny")
          for s in synthetic[:2])])
    assert "stand_still" in eb.controllers() and eb.bench_id() != base_id
    world = SimpleNamespace(is_aerial=False, tests=[], full_map=None)
    assert [s.kind for s in eb.scenarios_for(world)] == ["tiny", "tiny"]
    table = eb.tracker_table(world)
    legs = sum(s.n_legs for s in synthetic[:2])
    assert table.groupby("controller").size().to_dict() == {"stand_still": legs, "tracker": legs}
    assert set(table["kind"]) == {"tiny"}
    assert not table.loc[table["controller"] == "stand_still", "finished"].any()
    assert table.loc[table["controller"] == "tracker", "finished"].all()
    summary = gen.scenario_table(table.assign(algo=table["controller"], seed=0))
    assert set(summary["kind"]) == {"tiny"} and len(summary) == 2 * 2
    assert (table.loc[table["controller"] == "tracker", "inference_ms"] > 0).all()  # its time, measured
    with pytest.raises(ValueError, match="identifier other than raw"):
        controllers.register_controller("raw", stand_still)
    with pytest.raises(ValueError, match="benchmark's own"):
        controllers.unregister("tracker")
    with pytest.raises(ValueError, match="benchmark's own"):
        scenariosets.unregister("test")
    controllers.unregister("stand_still")
    scenariosets.unregister("tiny")
    assert scenariosets.extra() == () and "stand_still" not in eb.controllers()


def test_a_registered_planner_is_a_baseline_and_in_the_benchmark_planner_table(synthetic):
    """Extension by registration: a dummy planner, registered and nothing else, is planned and driven among the
    baselines and measured on every benchmark leg beside weighted A* and the straight line."""
    from vinepaper import planners
    from vinepaper.experiments.baselines import run_baselines

    calls = []

    def diagonal(grid, start, goal):  # the straight line at 20 points: the same length as the straight line's
        calls.append((start, goal))
        return planners.straight_line(grid, start, goal, n_points=20)

    def geometry(rows):  # the rows but their measured planning time
        return [{k: v for k, v in r.items() if k != "plan_ms"} for r in rows]

    scen = synthetic[:2]
    before = geometry(eb.planner_rows(scen))
    planners.register_planner("diagonal", diagonal, executed=True, benchmark=True)
    try:
        rows = eb.planner_rows(scen)
        legs = sum(s.n_legs for s in scen)
        assert geometry([r for r in rows if r["planner"] != "diagonal"]) == before  # the others' rows as they were
        mine = [r for r in rows if r["planner"] == "diagonal"]
        straight = [r for r in rows if r["planner"] == "straight_line"]
        assert len(mine) == len(straight) == legs == len(calls) and all(r["ok"] for r in mine)
        for m, st in zip(mine, straight, strict=True):
            assert (m["scenario"], m["leg"]) == (st["scenario"], st["leg"])
            assert m["path_length_m"] == pytest.approx(st["path_length_m"], rel=1e-9)
        runs = run_baselines(scen[0])
        assert [r.planner for r in runs] == [*planners.BASELINES] and runs[-1].planner == "diagonal"
        assert runs[-1].executed is not None and runs[-1].geometric.path_length_m > 0
        with pytest.raises(ValueError, match="new identifier"):
            planners.register_planner("weighted_astar", diagonal)
        with pytest.raises(ValueError, match="vinepaper's own"):
            planners.unregister_planner("astar")
    finally:
        planners.unregister_planner("diagonal")
    assert "diagonal" not in planners.PLANNERS and planners.BENCHMARK_PLANNERS == ["weighted_astar", "straight_line"]
    assert geometry(eb.planner_rows(scen)) == before


def test_a_registered_planner_is_measured_on_a_registered_scenario_sets_legs(synthetic, monkeypatch):
    """Both extensions at once, each registered and nothing else: the benchmark's scenarios are the new set's, and
    its planner table measures the new planner on every one of their legs, tagged with the set's kind."""
    from types import SimpleNamespace

    from vinepaper import planners
    from vinepaper.experiments import scenariosets

    monkeypatch.setattr(scenariosets, "SCENARIO_SETS", {})  # only the dummy set: a quick table
    scenariosets.register_scenario_set("tiny", lambda world: [
        bm.BenchmarkScenario(s.name, s.map, s.corners, s.waypoints, s.straight_line_m, s.choice, kind="tiny")
        for s in synthetic[:2]])
    planners.register_planner("diagonal", lambda grid, start, goal: planners.straight_line(grid, start, goal,
                                                                                          n_points=20),
                              benchmark=True)
    try:
        scen = eb.scenarios_for(SimpleNamespace(is_aerial=False, tests=[], full_map=None))
        rows = eb.planner_rows(scen)
        mine = [(r["scenario"], r["leg"], r["kind"]) for r in rows if r["planner"] == "diagonal"]
        assert mine == [(s.name, k, "tiny") for s in synthetic[:2] for k in range(s.n_legs)]
        assert {r["planner"] for r in rows} == {"weighted_astar", "straight_line", "diagonal"}
    finally:
        planners.unregister_planner("diagonal")
        scenariosets.unregister("tiny")
    assert "diagonal" not in planners.PLANNERS and scenariosets.extra() == ()


def test_the_default_registrations_are_the_benchmark_as_it_was(aerial):
    """The registered sets give the benchmark's scenarios in its order: aerial, synthetic, then the two tests."""
    from types import SimpleNamespace

    from vinepaper.experiments import scenariosets

    world = SimpleNamespace(is_aerial=True, full_map=aerial, tests=held_out_scenarios(aerial))
    sc = eb.scenarios_for(world)
    kinds = [s.kind for s in sc]
    assert kinds == sorted(kinds, key=("aerial", "synthetic", "test").index)
    assert [s.name for s in sc if s.kind == "test"] == ["test1", "test2"]
    assert len(sc) == len(SPEC["aerial"]) + len(SPEC["synthetic"]) + 2
    assert scenariosets.extra() == () and eb.controllers() == ("raw", "hybrid", "tracker", "mppi")


def test_fig1s_boxes_are_the_training_segments_the_test_crops_and_the_aerial_benchmark_crops():
    from types import SimpleNamespace as NS

    def crop(name, offset, shape, kind=None):
        return NS(name=name, map=NS(offset=offset, shape=shape), kind=kind)

    boxes, colors = gen.split_boxes([crop("290-990", (290, 990), (40, 120))], [crop("test1", (10, 20), (50, 60))],
                                    [crop("aerial-07", (500, 600), (80, 80), "aerial"),
                                     crop("synthetic-03", (0, 0), (80, 80), "synthetic")])
    assert boxes == {"train 290-990": (290, 990, 40, 120), "test test1": (10, 20, 50, 60), "07": (500, 600, 80, 80)}
    assert colors == {"train 290-990": "C0", "test test1": "C3", "07": "orange"}
