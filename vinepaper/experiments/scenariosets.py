"""The scenario benchmark's **scenario sets**, by registration.

A scenario set is a function of the :class:`vinepaper.sim.world.World` returning scenarios, each of ``kind`` the
set's name (by which the tables group it). Registering one is all it takes for the benchmark
(:func:`vinepaper.experiments.benchmark.scenarios_for`) to drive every agent and controller over it and for its
rows to appear in the leg tables (``docs/architecture.md#where-new-things-go``)::

    from vinepaper.experiments import scenariosets

    scenariosets.register_scenario_set("my_crops", lambda world: my_scenarios(world))

The default sets are the benchmark's own (``aerial``, ``synthetic``, ``test``). A set beyond them changes the
benchmark's id (:func:`vinepaper.experiments.benchmark.bench_id`), so leg tables driven without it are driven
again. The agent-free controllers are registered in :mod:`vinepaper.experiments.controllers`.
"""

from __future__ import annotations

from collections.abc import Callable

#: name -> ``scenarios(world) -> list of scenarios`` (each of kind ``name``); in the benchmark's order
SCENARIO_SETS: dict[str, Callable] = {}
DEFAULT_SCENARIO_SETS = ("aerial", "synthetic", "test")


def register_scenario_set(name: str, scenarios: Callable) -> None:
    """Make ``scenarios(world)`` a scenario set of the benchmark under ``name``."""
    if not name.isidentifier():
        raise ValueError(f"a scenario set's name must be an identifier, got {name!r}")
    SCENARIO_SETS[name] = scenarios


def unregister(name: str) -> None:
    """Remove a scenario set registered beyond the defaults (a test's, say)."""
    if name in DEFAULT_SCENARIO_SETS:
        raise ValueError(f"{name!r} is one of the benchmark's own and stays registered")
    SCENARIO_SETS.pop(name, None)


def extra() -> tuple[str, ...]:
    """The sets registered beyond the defaults, sorted (they enter the benchmark's id)."""
    return tuple(sorted({*SCENARIO_SETS} - {*DEFAULT_SCENARIO_SETS}))


def scenarios(world) -> list:
    """Every registered set's scenarios for ``world``, set after set; a set with no scenarios on this map (the
    aerial set on a synthetic world) adds none."""
    return [sc for build in SCENARIO_SETS.values() for sc in build(world)]


# ------------------------------------------------------------------------------------ the defaults
def _benchmark_set(kind: str) -> Callable:
    def build(world):
        from vinepaper.sim.benchmark import load_benchmark

        if kind == "aerial":
            return load_benchmark(world.full_map, kinds=("aerial",)) if world.is_aerial else []
        return load_benchmark(kinds=("synthetic",))

    return build


def _test_set(world) -> list:
    """The world's two test scenarios (kind ``"test"``, named ``test<N>``), so one table holds both."""
    from vinepaper.sim.benchmark import BenchmarkScenario

    return [BenchmarkScenario(f"test{t.name}", t.map, t.corners, t.waypoints, t.straight_line_m, t.choice, kind="test")
            for t in world.tests]


for _kind in ("aerial", "synthetic"):
    register_scenario_set(_kind, _benchmark_set(_kind))
register_scenario_set("test", _test_set)
