"""The benchmark's agent-free **controllers**, by registration: each follows weighted A*'s path of a leg from the
leg's start, at rest, heading pi/2, with no learning, and says where it drove.

Registering one is all it takes for the benchmark (:func:`vinepaper.experiments.benchmark.run_legs`,
:func:`~vinepaper.experiments.benchmark.tracker_table`) to drive it on every leg and for its rows to appear in the
leg tables beside the agents' (``docs/architecture.md#where-new-things-go``)::

    from vinepaper.experiments import controllers

    def stand_still(path_m, heading, grid, max_steps):
        return controllers.Followed(path_m[:1], np.array([heading]), reached=False)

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

import numpy as np


@dataclass(frozen=True)
class Followed:
    """Where an agent-free controller drove one leg: positions ``(T + 1, 2)`` [m], headings ``(T + 1,)`` [rad],
    and whether it reached the leg's goal."""

    points: np.ndarray
    thetas: np.ndarray
    reached: bool


@dataclass(frozen=True)
class Controller:
    """A registered controller: ``follow(path_m, heading, grid, max_steps) -> Followed``; ``committed`` when its
    benchmark table is too slow to drive in a notebook and is committed instead (:func:`controller_table`)."""

    name: str
    follow: Callable
    committed: bool = False


#: name -> Controller, in the tables' order
CONTROLLERS: dict[str, Controller] = {}
DEFAULT_CONTROLLERS = ("tracker", "mppi")


def register_controller(name: str, follow: Callable, *, committed: bool = False) -> None:
    """Make ``follow`` a controller of the benchmark under ``name`` (an identifier other than ``raw`` and
    ``hybrid``, which drive agents)."""
    if not name.isidentifier() or name in ("raw", "hybrid"):
        raise ValueError(f"a controller's name must be an identifier other than raw and hybrid, got {name!r}")
    CONTROLLERS[name] = Controller(name, follow, committed)


def unregister(name: str) -> None:
    """Remove a controller registered beyond the defaults (a test's, say)."""
    if name in DEFAULT_CONTROLLERS:
        raise ValueError(f"{name!r} is one of the benchmark's own and stays registered")
    CONTROLLERS.pop(name, None)


# ------------------------------------------------------------------------------------ the defaults
def _tracker(path_m, heading, grid, max_steps) -> Followed:
    """Weighted A*'s path followed by the pure-pursuit tracker (:func:`vinepaper.planners.tracking.track_path`)."""
    from vinepaper.planners.tracking import TrackerParams, track_path

    r = track_path(path_m, heading, grid=grid, params=TrackerParams(max_steps=max_steps))
    return Followed(r.points, r.states[:, 2], bool(r.reached))


def follow_mppi(path_m, heading, grid, max_steps, params=None) -> Followed:
    """Weighted A*'s path followed by MPPI (:func:`vinepaper.planners.mppi.mppi_path`) with ``params`` (default:
    the settings chosen on the validation legs, :func:`mppi_settings`)."""
    from dataclasses import replace

    from vinepaper.planners.mppi import MPPIParams, mppi_path

    mp = replace(params or MPPIParams(**_chosen()), max_steps=max_steps)
    r = mppi_path(path_m, heading, grid=grid, params=mp)
    return Followed(r.states[:, :2], r.states[:, 2], bool(r.reached))


register_controller("tracker", _tracker)
register_controller("mppi", follow_mppi, committed=True)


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
    """The candidate that finishes the most validation legs; ties go to fewer collision steps per leg, then fewer
    steps (median of the finished legs), then the earlier candidate."""
    import json

    order = {k: i for i, k in enumerate(dict.fromkeys(table["settings"]))}
    score = table.groupby("settings").apply(lambda g: (
        -g["finished"].mean(), g["collision_steps"].mean(),
        g.loc[g["finished"].astype(bool), "n_steps"].median() if g["finished"].any() else float("inf"),
        order[g.name]), include_groups=False)
    return json.loads(min(score.index, key=lambda k: score[k]))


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
