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
leg table does not depend on them (this module is not among its step's inputs).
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


def _mppi(path_m, heading, grid, max_steps, params=None) -> Followed:
    """Weighted A*'s path followed by MPPI (:func:`vinepaper.planners.mppi.mppi_path`) with ``params`` (default:
    the settings chosen on the validation legs, :func:`mppi_settings`)."""
    from dataclasses import replace

    from vinepaper.planners.mppi import MPPIParams, mppi_path

    mp = replace(params or MPPIParams(**_chosen()), max_steps=max_steps)
    r = mppi_path(path_m, heading, grid=grid, params=mp)
    return Followed(r.states[:, :2], r.states[:, 2], bool(r.reached))


register_controller("tracker", _tracker)
register_controller("mppi", _mppi, committed=True)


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


def _settings_key(settings: dict) -> str:
    import json

    return json.dumps(settings, sort_keys=True)


def drive(name: str, scenarios, settings: dict | None = None, *, progress: str | None = None) -> list[dict]:
    """Every leg of ``scenarios`` driven by controller ``name`` (MPPI with ``settings`` over its defaults), one
    row per leg (:func:`vinepaper.experiments.benchmark.leg_rows`) tagged with the controller and its settings;
    ``progress``: a bar with this title, scenario by scenario (with rate and ETA)."""
    from tqdm.auto import tqdm

    from vinepaper.experiments import benchmark as eb

    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: one of {', '.join(CONTROLLERS)}")
    settings = dict(settings or {})
    if settings and name != "mppi":
        raise ValueError(f"only MPPI takes settings here, not {name!r}")
    if name == "mppi":
        from vinepaper.config import from_dict
        from vinepaper.planners.mppi import MPPIParams

        mp = from_dict(MPPIParams, settings, where="MPPI settings")  # an unknown key or a bad value is refused

        def follow(path_m, heading, grid, max_steps):
            return _mppi(path_m, heading, grid, max_steps, params=mp)

        CONTROLLERS["_candidate"] = Controller("_candidate", follow)
        driving = "_candidate"
    else:
        driving = name
    runs = []
    try:
        for sc in tqdm(scenarios, desc=progress, unit="scenario", disable=progress is None):  # legs are independent
            runs += eb.run_legs(None, [sc], driving)
    finally:
        CONTROLLERS.pop("_candidate", None)
    return [{"controller": name, "k_m": float("nan"), "settings": _settings_key(settings), **r}
            for r in eb.leg_rows(runs, scenarios)]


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


def _finish(rows, world, what: str):
    import json

    import pandas as pd

    from vinepaper import provenance
    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import steps

    table = pd.DataFrame(rows)
    st = provenance.stamp(profile=None, map_name=world.map_name, map_sha256=world.map_sha256,
                          inputs=steps.input_hashes("controllers"))
    table.insert(0, "map", world.map_name)
    table["table"] = what
    table["bench_id"] = eb.bench_id()
    for key in ("commit", "dirty", "map_sha256"):
        table[key] = st[key]
    table["versions"] = json.dumps(st["versions"], sort_keys=True)
    table["inputs"] = json.dumps(st["inputs"], sort_keys=True)
    return table


def _write(table, path) -> None:
    from vinepaper.io import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False, compression={"method": "gzip", "mtime": 0}))


def round_two(table, changes=MPPI_ROUND_TWO) -> list[dict]:
    """The second round's candidates: the choice of ``table`` (round one's rows, :func:`choose`) with each of
    ``changes`` over it, those already driven left out."""
    best, seen = choose(table), set(table["settings"])
    out = [{**best, **c} for c in changes]
    return [c for i, c in enumerate(out) if _settings_key(c) not in seen and c not in out[:i]]


def validation_table(world, name: str = "mppi", *, candidates=MPPI_CANDIDATES, second=MPPI_ROUND_TWO,
                     n_synthetic: int | None = None, cores: int = 1, write: bool = False, log=print):
    """Every candidate's rows on the validation legs (:func:`vinepaper.experiments.validation.scenarios_for`),
    ``cores`` candidates at a time: round one (``candidates``), then round one's choice with each of ``second`` over
    it (:func:`round_two`; none: ``()``); written to :func:`table_file` ``(name, "validation")`` with ``write``."""
    import pandas as pd

    from vinepaper.experiments import validation

    scenarios = validation.scenarios_for(world, **({} if n_synthetic is None else {"n_synthetic": n_synthetic}))
    rows = []
    bar = None if cores > 1 else "validation legs"  # one bar where one process drives
    for rnd in (1, 2):
        cands = list(candidates) if rnd == 1 else round_two(pd.DataFrame(rows), second) if second else []
        for cand, part in zip(cands, _map(lambda c: drive(name, scenarios, c, progress=bar), cands, cores),
                              strict=True):
            rows += part
            log(f"{name} {_settings_key(cand)}: {sum(r['finished'] for r in part)} of {len(part)} validation legs "
                f"finished, {sum(r['collision_steps'] for r in part) / max(len(part), 1):.1f} collision steps per "
                f"leg (round {rnd})")
    table = _finish(rows, world, "validation")
    if write:
        _write(table, table_file(name, "validation"))
    return table


def benchmark_table(world, name: str = "mppi", *, settings: dict | None = None, cores: int = 1, write: bool = False,
                    log=print):
    """Controller ``name`` on every benchmark leg with ``settings`` (MPPI: default, those the committed validation
    table chooses), ``cores`` parts of the scenarios at a time (the legs are independent: the same table);
    written to :func:`table_file` ``(name, "benchmark")`` with ``write``."""
    from vinepaper.experiments import benchmark as eb

    settings = mppi_settings() if settings is None and name == "mppi" else dict(settings or {})
    scenarios = eb.scenarios_for(world)
    cores = max(1, min(int(cores), len(scenarios)))
    parts = [scenarios[i * len(scenarios) // cores:(i + 1) * len(scenarios) // cores] for i in range(cores)]
    bar = None if cores > 1 else "benchmark legs"
    rows = [r for part in _map(lambda p: drive(name, p, settings, progress=bar), parts, cores) for r in part]
    table = _finish(rows, world, "benchmark")
    if write:
        _write(table, table_file(name, "benchmark"))
    log(f"{name} {_settings_key(settings)}: {int(table['finished'].sum())} of {len(table)} benchmark legs finished")
    return table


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


def collect(world, names=None, *, compute_missing: bool = True, skip_missing: bool = False, log=print):
    """Every registered controller's benchmark legs (``names``: a subset), concatenated: a committed controller's
    table where it was driven on this map, against this benchmark, with the settings it would be driven with now
    and by the code there is now (:func:`current`);
    otherwise (and for every controller that is not committed: the tracker, in seconds) driven now, in memory, or,
    with ``skip_missing``, left out (saying so: MPPI takes minutes over the benchmark)."""
    import pandas as pd

    from vinepaper.experiments import benchmark as eb

    parts = []
    for name in (CONTROLLERS if names is None else names):
        c = CONTROLLERS[name]
        if c.committed:
            f = table_file(name, "benchmark")
            want = _settings_key(mppi_settings() if name == "mppi" else {})
            t = pd.read_csv(f, dtype={"scenario": str}) if f.exists() else None
            ok = t is not None and set(t["map"]) == {world.map_name} and set(t["bench_id"]) == {eb.bench_id()} \
                and set(t["settings"]) == {want} and current(t)
            if not ok and not compute_missing:
                raise FileNotFoundError(f"{f} is missing or out of date: run `vinepaper controllers --name {name}`")
            if ok:
                parts.append(t)
                continue
            if skip_missing:
                log(f"{name}: no committed benchmark table for this map, benchmark and settings; not shown (drive it "
                    f"with `vinepaper controllers --name {name}`)")
                continue
            log(f"{name}: its committed benchmark table is {'missing' if t is None else 'out of date'}; driving it now "
                "(kept in memory)")
            parts.append(benchmark_table(world, name, log=log))
        else:
            parts.append(pd.DataFrame(drive(name, eb.scenarios_for(world))).assign(map=world.map_name))
    return pd.concat(parts, ignore_index=True)


_WORK: tuple = ()


def _map(fn, items, cores: int):
    """``[fn(x) for x in items]``, ``cores`` at a time in forked processes (each inherits ``fn``; nothing is
    pickled but the results)."""
    global _WORK
    items = list(items)
    if cores <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    import multiprocessing as mp

    _WORK = (fn, items)
    try:
        with mp.get_context("fork").Pool(min(cores, len(items))) as pool:
            return pool.map(_one, range(len(items)))
    finally:
        _WORK = ()


def _one(i: int):
    fn, items = _WORK
    return fn(items[i])
