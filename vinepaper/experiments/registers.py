"""What the scenario benchmark drives, by registration: its **scenario sets** and its agent-free **controllers**.

A scenario set is a function of the :class:`vinepaper.sim.world.World` returning scenarios (each with a ``kind``,
the set's name, by which the tables group it); a controller follows weighted A*'s path of a leg from the leg's
start, at rest, heading pi/2, with no learning, and says where it drove. Registering one is all it takes for the
benchmark (:func:`vinepaper.experiments.benchmark.scenarios_for`, :func:`~vinepaper.experiments.benchmark.run_legs`,
:func:`~vinepaper.experiments.benchmark.tracker_table`) to drive it and for its rows to appear in the leg tables
(``docs/architecture.md#extending``)::

    from vinepaper.experiments import registers

    def stand_still(path_m, heading, grid, max_steps):
        start = path_m[:1]
        return registers.Followed(start, np.array([heading]), reached=False)

    registers.register_controller("stand_still", stand_still)
    registers.register_scenario_set("my_crops", lambda world: my_scenarios(world))

The default registrations are the benchmark's own (``aerial``, ``synthetic``, ``test``; ``tracker``). A set or
controller beyond them changes the benchmark's id (:func:`vinepaper.experiments.benchmark.bench_id`), so leg
tables driven without it are driven again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Followed:
    """Where an agent-free controller drove one leg: positions ``(T + 1, 2)`` [m], headings ``(T + 1,)`` [rad],
    and whether it reached the leg's goal."""

    points: np.ndarray
    thetas: np.ndarray
    reached: bool


#: name -> ``follow(path_m, heading, grid, max_steps) -> Followed``
CONTROLLERS: dict[str, Callable] = {}
#: name -> ``scenarios(world) -> list of scenarios`` (each of kind ``name``); in the benchmark's order
SCENARIO_SETS: dict[str, Callable] = {}
DEFAULT_CONTROLLERS = ("tracker",)
DEFAULT_SCENARIO_SETS = ("aerial", "synthetic", "test")


def register_controller(name: str, follow: Callable) -> None:
    """Make ``follow`` a controller of the benchmark under ``name`` (an identifier, not ``raw`` or ``hybrid``,
    which drive agents)."""
    if not name.isidentifier() or name in ("raw", "hybrid"):
        raise ValueError(f"a controller's name must be an identifier other than raw and hybrid, got {name!r}")
    CONTROLLERS[name] = follow


def register_scenario_set(name: str, scenarios: Callable) -> None:
    """Make ``scenarios(world)`` a scenario set of the benchmark under ``name``."""
    if not name.isidentifier():
        raise ValueError(f"a scenario set's name must be an identifier, got {name!r}")
    SCENARIO_SETS[name] = scenarios


def unregister(name: str) -> None:
    """Remove a controller or scenario set registered beyond the defaults (a test's, say)."""
    if name in DEFAULT_CONTROLLERS or name in DEFAULT_SCENARIO_SETS:
        raise ValueError(f"{name!r} is one of the benchmark's own and stays registered")
    CONTROLLERS.pop(name, None)
    SCENARIO_SETS.pop(name, None)


def extra() -> tuple[str, ...]:
    """The registrations beyond the defaults, sorted (they enter the benchmark's id)."""
    return tuple(sorted({*CONTROLLERS} - {*DEFAULT_CONTROLLERS} | {*SCENARIO_SETS} - {*DEFAULT_SCENARIO_SETS}))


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


def _tracker(path_m, heading, grid, max_steps) -> Followed:
    """Weighted A*'s path followed by the pure-pursuit tracker of notebook 03 (:func:`vinepaper.planners.tracking.
    track_path`)."""
    from vinepaper.planners.tracking import TrackerParams, track_path

    r = track_path(path_m, heading, grid=grid, params=TrackerParams(max_steps=max_steps))
    return Followed(r.points, r.states[:, 2], bool(r.reached))


for _kind in ("aerial", "synthetic"):
    register_scenario_set(_kind, _benchmark_set(_kind))
register_scenario_set("test", _test_set)
register_controller("tracker", _tracker)
