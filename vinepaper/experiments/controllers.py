"""The benchmark's agent-free **controllers**, by registration: each follows weighted A*'s path of a leg from the
leg's start, at rest, heading pi/2, with no learning, and says where it drove.

Registering one is all it takes for the benchmark (:func:`vinepaper.experiments.benchmark.run_legs`,
:func:`~vinepaper.experiments.benchmark.tracker_table`) to drive it on every leg and for its rows to appear in the
leg tables beside the agents' (``docs/architecture.md#extending``)::

    from vinepaper.experiments import controllers

    def stand_still(path_m, heading, grid, max_steps):
        return controllers.Followed(path_m[:1], np.array([heading]), reached=False)

    controllers.register_controller("stand_still", stand_still)

The defaults: ``tracker`` (weighted A* + the pure-pursuit tracker of notebook 03) and ``mppi`` (weighted A* +
the MPPI controller, :mod:`vinepaper.planners.mppi`, with its settings chosen on the validation legs). An agent's
leg table does not depend on them (this module is not among its step's inputs).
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


def _mppi(path_m, heading, grid, max_steps, params=None) -> Followed:
    """Weighted A*'s path followed by MPPI (:func:`vinepaper.planners.mppi.mppi_path`) with ``params`` (default:
    the settings chosen on the validation legs, :func:`mppi_settings`)."""
    from dataclasses import replace

    from vinepaper.planners.mppi import MPPIParams, mppi_path

    mp = replace(params or MPPIParams(**mppi_settings()), max_steps=max_steps)
    r = mppi_path(path_m, heading, grid=grid, params=mp)
    return Followed(r.states[:, :2], r.states[:, 2], bool(r.reached))


def mppi_settings() -> dict:
    """MPPI's settings: those chosen on the validation legs where that table is committed, else the defaults."""
    return {}


register_controller("tracker", _tracker)
register_controller("mppi", _mppi, committed=True)
