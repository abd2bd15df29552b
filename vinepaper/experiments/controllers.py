"""The benchmark's agent-free **controllers**, by registration: each follows weighted A*'s path of a leg from the
leg's start, at rest, heading pi/2, with no learning, inside the episode loop every agent is evaluated by
(:class:`vinepaper.planners.following.Following` in :func:`vinepaper.experiments.evaluation.drive`), so its legs
end by the agents' rules.

Registering one is all it takes for the benchmark (:func:`vinepaper.experiments.benchmark.run_legs`,
:func:`~vinepaper.experiments.benchmark.tracker_table`) to drive it on every leg and for its rows to appear in the
leg tables beside the agents' (``docs/architecture.md#where-new-things-go``). A controller is
``start(path_m, grid, params) -> step``, ``step(robot_state) -> torques`` for one robot (``params``: the MDP's,
with its robot, control step and torque limit; :mod:`vinepaper.planners.following`)::

    from vinepaper.experiments import controllers

    def stand_still(path_m, grid, params):
        return lambda robot_state: np.zeros(4)

    controllers.register_controller("stand_still", stand_still)

The defaults: ``tracker`` (weighted A* + the pure-pursuit tracker of notebook 03) and ``mppi`` (weighted A* +
the MPPI controller, :mod:`vinepaper.planners.mppi`, with its settings chosen on the validation legs). An agent's
leg table does not depend on them (this module is not among its step's inputs). Their tables (MPPI's settings
chosen on the validation legs, then the benchmark) are driven and collected by
:mod:`vinepaper.experiments.controllertables`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

from vinepaper import vocabulary


@dataclass(frozen=True)
class Controller:
    """A registered controller: ``start(path_m, grid, params) -> step`` (this module's docstring); ``committed``
    when its benchmark table is too slow to drive in a notebook and is committed instead (:func:`controller_table`)."""

    name: str
    start: Callable
    committed: bool = False


#: name -> Controller, in the tables' order
CONTROLLERS: dict[str, Controller] = {}
#: vinepaper's own, registered below (their labels, colours and order: :data:`vinepaper.vocabulary.CONTROLLERS`)
DEFAULT_CONTROLLERS = vocabulary.CONTROLLERS


def register_controller(name: str, start: Callable, *, committed: bool = False) -> None:
    """Make ``start`` (``start(path_m, grid, params) -> step``) a controller of the benchmark under ``name`` (an
    identifier other than ``raw`` and ``hybrid``, which drive agents)."""
    if not name.isidentifier() or name in ("raw", "hybrid"):
        raise ValueError(f"a controller's name must be an identifier other than raw and hybrid, got {name!r}")
    if not callable(start):
        raise TypeError(f"a controller is a function start(path_m, grid, params) -> step, got {type(start).__name__}")
    CONTROLLERS[name] = Controller(name, start, committed)


def unregister(name: str) -> None:
    """Remove a controller registered beyond the defaults (a test's, say)."""
    if name in DEFAULT_CONTROLLERS:
        raise ValueError(f"{name!r} is one of the benchmark's own and stays registered")
    CONTROLLERS.pop(name, None)


# ------------------------------------------------------------------------------------ the defaults
def _tracker(path_m, grid, params):
    """Weighted A*'s path followed by the pure-pursuit tracker of notebook 03
    (:func:`vinepaper.planners.following.pursuit`), clipped to the MDP's torque limit, on its robot."""
    from vinepaper.planners.following import pursuit
    from vinepaper.planners.tracking import TrackerParams

    return pursuit(path_m, grid, TrackerParams(torque_limit=params.action_limit), params.robot)


def start_mppi(path_m, grid, params, settings=None):
    """Weighted A*'s path followed by MPPI (:func:`vinepaper.planners.mppi.mppi_step`) on the MDP's robot and
    control step, with ``settings`` (an ``MPPIParams``; default: the settings chosen on the validation legs,
    :func:`mppi_settings`)."""
    from vinepaper.planners.mppi import MPPIParams, mppi_step

    return mppi_step(path_m, grid, settings or MPPIParams(**_chosen()), params.robot, params.dt)


register_controller("tracker", _tracker)
register_controller("mppi", start_mppi, committed=True)
if tuple(CONTROLLERS) != DEFAULT_CONTROLLERS:  # pragma: no cover - the vocabulary and the registrations disagree
    raise RuntimeError(f"vinepaper.experiments.controllers registers {tuple(CONTROLLERS)}, but the vocabulary names "
                       f"{DEFAULT_CONTROLLERS}: give each its Term in vinepaper/vocabulary.py, in this order")


def committed() -> tuple[str, ...]:
    """The controllers whose tables are committed (``vinepaper controllers --name``), in the tables' order."""
    return tuple(n for n, c in CONTROLLERS.items() if c.committed)


# ------------------------------------------------------------------ MPPI's settings, chosen on validation legs
#: Round one of the candidates: MPPI's defaults and one change at a time of each of its main settings (samples,
#: horizon, temperature, noise, and the weights of collision and progress), driven over the validation legs; the
#: benchmark plays no part.
MPPI_CANDIDATES = ({}, {"samples": 64}, {"horizon": 20}, {"horizon": 60}, {"temperature": 10.0},
                   {"noise_std": 2.0}, {"noise_std": 6.0}, {"w_collision": 20.0}, {"w_progress": 150.0})
#: Round two: round one's choice with one more change at a time (a coordinate search: the progress weight against
#: the ground and collision terms that stall a short horizon, and a longer horizon still).
MPPI_ROUND_TWO = ({"w_progress": 150.0}, {"w_progress": 300.0}, {"w_collision": 1.0}, {"horizon": 80})
#: The columns of a controller table that re-derive exactly (the measured times do not).
COLUMNS = ("controller", "settings", "scenario", "kind", "leg", "leg_kind", "finished", "end_reason", "failure",
           "path_length_m", "avg_impassability_pct", "max_impassability_pct", "n_steps", "collision_steps")


def table_file(name: str, what: str):
    """Where controller ``name``'s committed table ``what`` (``"validation"`` or ``"benchmark"``) lies:
    ``pretrained/controllers/<name>-<what>.csv.gz``."""
    from vinepaper import paths

    if what not in ("validation", "benchmark"):
        raise ValueError(f"a controller's table is its validation or benchmark table, not {what!r}")
    return paths.PRETRAINED / "controllers" / f"{name}-{what}.csv.gz"


def settings_key(settings: dict) -> str:
    """How a table names the settings it was driven with: their changes to the defaults, as sorted JSON."""
    import json

    return json.dumps(settings, sort_keys=True)


def choose(table) -> dict:
    """The candidate settings that finish the most validation legs; ties go to fewer collision steps per leg, then
    fewer steps (median of the finished legs), then the earlier candidate
    (:func:`vinepaper.experiments.choice.best`)."""
    import json

    from vinepaper.experiments.choice import best

    order = {k: i for i, k in enumerate(dict.fromkeys(table["settings"]))}
    return json.loads(best(table, "settings", order.__getitem__))


def current(table) -> bool:
    """Whether a committed controller table was driven by the code there is now: the inputs it records (the
    controllers step's, :func:`vinepaper.experiments.steps.input_hashes`) are those files' digests now. A table
    records its settings as changes to the defaults, so one driven before the defaults or the cost changed is
    not current."""
    import json

    from vinepaper.experiments import steps

    if "inputs" not in table or table.empty:
        return False
    want = steps.input_hashes("controllers")
    try:
        return all(json.loads(v) == want for v in set(table["inputs"]))
    except (TypeError, ValueError):
        return False


def mppi_settings() -> dict:
    """MPPI's settings: those the committed validation table chooses (:func:`choose`) where it is
    :func:`current`, else its defaults."""
    import pandas as pd

    f = table_file("mppi", "validation")
    if not f.exists():
        return {}
    table = pd.read_csv(f, dtype={"scenario": str})
    return choose(table) if current(table) else {}


def _chosen() -> dict:
    import os

    f = table_file("mppi", "validation")
    return dict(_chosen_cached(str(f), os.stat(f).st_mtime_ns if f.exists() else 0))


@lru_cache(maxsize=4)
def _chosen_cached(path: str, mtime_ns: int) -> tuple:  # the file's time only keys the cache
    return tuple(mppi_settings().items())
