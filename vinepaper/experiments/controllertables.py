"""The agent-free controllers' tables (:mod:`vinepaper.experiments.controllers` registers them): a controller driven
over the validation legs (MPPI: every candidate of its settings, in two rounds) and over the benchmark's legs, the
tables written to ``pretrained/controllers/`` with their provenance, and collected for the notebooks (a committed
table where it is current, the others driven now). ``vinepaper controllers --name mppi`` drives both."""

from __future__ import annotations

from vinepaper.experiments import controllers as ct


def drive(name: str, scenarios, settings: dict | None = None, *, progress: str | None = None) -> list[dict]:
    """Every leg of ``scenarios`` driven by controller ``name`` (MPPI with ``settings`` over its defaults), one
    row per leg (:func:`vinepaper.experiments.benchmark.leg_rows`) tagged with the controller and its settings;
    ``progress``: a bar with this title, scenario by scenario (with rate and ETA)."""
    from tqdm.auto import tqdm

    from vinepaper.experiments import benchmark as eb

    if name not in ct.CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: one of {', '.join(ct.CONTROLLERS)}")
    settings = dict(settings or {})
    if settings and name != "mppi":
        raise ValueError(f"only MPPI takes settings here, not {name!r}")
    if name == "mppi":
        from vinepaper.config import from_dict
        from vinepaper.planners.mppi import MPPIParams

        mp = from_dict(MPPIParams, settings, where="MPPI settings")  # an unknown key or a bad value is refused

        def start(path_m, grid, params):
            return ct.start_mppi(path_m, grid, params, settings=mp)

        ct.CONTROLLERS["_candidate"] = ct.Controller("_candidate", start)
        driving = "_candidate"
    else:
        driving = name
    runs = []
    try:
        for sc in tqdm(scenarios, desc=progress, unit="scenario", disable=progress is None):  # legs are independent
            runs += eb.run_legs(None, [sc], driving)
    finally:
        ct.CONTROLLERS.pop("_candidate", None)
    return [{"controller": name, "k_m": float("nan"), "settings": ct.settings_key(settings), **r}
            for r in eb.leg_rows(runs, scenarios)]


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


def round_two(table, changes=ct.MPPI_ROUND_TWO) -> list[dict]:
    """The second round's candidates: the choice of ``table`` (round one's rows,
    :func:`~vinepaper.experiments.controllers.choose`) with each of ``changes`` over it, those already driven left
    out."""
    best, seen = ct.choose(table), set(table["settings"])
    out = [{**best, **c} for c in changes]
    return [c for i, c in enumerate(out) if ct.settings_key(c) not in seen and c not in out[:i]]


def validation_table(world, name: str = "mppi", *, candidates=ct.MPPI_CANDIDATES, second=ct.MPPI_ROUND_TWO,
                     n_synthetic: int | None = None, cores: int = 1, write: bool = False, log=print):
    """Every candidate's rows on the validation legs (:func:`vinepaper.experiments.validation.scenarios_for`),
    ``cores`` candidates at a time: round one (``candidates``), then round one's choice with each of ``second`` over
    it (:func:`round_two`; none: ``()``); written to :func:`~vinepaper.experiments.controllers.table_file`
    ``(name, "validation")`` with ``write``."""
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
            log(f"{name} {ct.settings_key(cand)}: {sum(r['finished'] for r in part)} of {len(part)} validation legs "
                f"finished, {sum(r['collision_steps'] for r in part) / max(len(part), 1):.1f} collision steps per "
                f"leg (round {rnd})")
    table = _finish(rows, world, "validation")
    if write:
        _write(table, ct.table_file(name, "validation"))
    return table


def benchmark_table(world, name: str = "mppi", *, settings: dict | None = None, cores: int = 1, write: bool = False,
                    log=print):
    """Controller ``name`` on every benchmark leg with ``settings`` (MPPI: default, those the committed validation
    table chooses), ``cores`` parts of the scenarios at a time (the legs are independent: the same table);
    written to :func:`~vinepaper.experiments.controllers.table_file` ``(name, "benchmark")`` with ``write``."""
    from vinepaper.experiments import benchmark as eb

    settings = ct.mppi_settings() if settings is None and name == "mppi" else dict(settings or {})
    scenarios = eb.scenarios_for(world)
    cores = max(1, min(int(cores), len(scenarios)))
    parts = [scenarios[i * len(scenarios) // cores:(i + 1) * len(scenarios) // cores] for i in range(cores)]
    bar = None if cores > 1 else "benchmark legs"
    rows = [r for part in _map(lambda p: drive(name, p, settings, progress=bar), parts, cores) for r in part]
    table = _finish(rows, world, "benchmark")
    if write:
        _write(table, ct.table_file(name, "benchmark"))
    log(f"{name} {ct.settings_key(settings)}: {int(table['finished'].sum())} of {len(table)} benchmark legs finished")
    return table


def collect(world, names=None, *, compute_missing: bool = True, skip_missing: bool = False, log=print):
    """Every registered controller's benchmark legs (``names``: a subset), concatenated: a committed controller's
    table where it was driven on this map, against this benchmark, with the settings it would be driven with now
    and by the code there is now (:func:`~vinepaper.experiments.controllers.current`);
    otherwise (and for every controller that is not committed: the tracker, in seconds) driven now, in memory, or,
    with ``skip_missing``, left out (saying so: MPPI takes minutes over the benchmark)."""
    import pandas as pd

    from vinepaper.experiments import benchmark as eb

    parts = []
    for name in (ct.CONTROLLERS if names is None else names):
        c = ct.CONTROLLERS[name]
        if c.committed:
            f = ct.table_file(name, "benchmark")
            want = ct.settings_key(ct.mppi_settings() if name == "mppi" else {})
            t = pd.read_csv(f, dtype={"scenario": str}) if f.exists() else None
            ok = t is not None and set(t["map"]) == {world.map_name} and set(t["bench_id"]) == {eb.bench_id()} \
                and set(t["settings"]) == {want} and ct.current(t)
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
