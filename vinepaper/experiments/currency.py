"""Whether a committed run's results are current: each result's recorded inputs against the files its step reads
now (:mod:`vinepaper.experiments.steps`), and a registered table's settings against its profile's
(:mod:`vinepaper.experiments.runtables`). The pipeline installs a current result instead of computing it again."""

from __future__ import annotations

import json
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments import steps


def committed_result_state(run: Path, *, map_name: str, map_sha256: str | None, code_root=None,
                           data_root=None) -> dict[str, str | None]:
    """``{"evaluate": reason or None, "benchmark": ..., "perturb": ...}`` for the committed run directory ``run``:
    None where its result there is current (it can be installed instead of re-derived)."""
    import pandas as pd

    from vinepaper.experiments import runtables

    run = Path(run)
    policy = run / paths.POLICY_FILE
    out: dict[str, str | None] = {}
    if not policy.exists():
        return {name: "no policy" for name in ("evaluate", *steps.TABLES)}
    ev = run / "evaluation.json"
    if ev.exists():
        try:
            recorded = json.loads(ev.read_text()).get("provenance")
        except ValueError:
            recorded = None
        out["evaluate"] = steps.out_of_date(
            recorded, steps.input_hashes("evaluate", policy, code_root=code_root, data_root=data_root),
            map_name=map_name, map_sha256=map_sha256)
    else:
        out["evaluate"] = "no evaluation.json"
    for name, file in steps.TABLES.items():
        legs = run / file
        if legs.exists():
            registered = name in runtables.REGISTRY or name == runtables.BENCHMARK.step  # its settings are checked
            # too: read it whole, once
            text = runtables.get(name).text_columns if registered else ()
            try:
                table = pd.read_csv(legs, dtype={c: str for c in text}) if registered else \
                    pd.read_csv(legs, usecols=lambda c: c in ("inputs", "map", "map_sha256"))
            except (OSError, ValueError):
                table = None
            out[name] = steps.out_of_date(steps.recorded_inputs_of_legs(table),
                                          steps.input_hashes(name, policy, code_root=code_root, data_root=data_root),
                                          map_name=map_name, map_sha256=map_sha256)
            if out[name] is None and registered:
                out[name] = settings_differ(name, table, paths.RunId.of(run).profile)
        else:
            out[name] = f"no {file}"
    return out


def settings_differ(step: str, table, profile: str) -> str | None:
    """Why ``table``, the registered table ``step`` of a run of ``profile``
    (:mod:`vinepaper.experiments.runtables`), is not what that profile asks for now (its rollouts per scenario, its
    validation vineyards, its episode limit), or None: the settings it records, read back from it, against the
    profile's."""
    from vinepaper.experiments import runtables
    from vinepaper.profiles import load_profile

    spec = runtables.get(step)
    try:
        want = spec.settings_for(load_profile(profile))
        have = spec.settings_of(table)
    except Exception as e:  # noqa: BLE001 - a table without its settings, or a run of no known profile, is named
        return f"its settings cannot be read ({type(e).__name__}: {e})"
    # a setting the table cannot tell is not compared (a table of raw legs says nothing of the hybrid's spacings)
    diff = {k: (have[k], v) for k, v in want.items() if k in have and have[k] != v}
    if not diff:
        return None
    return "it was driven with " + ", ".join(f"{k} = {a} where its profile now asks for {b}"
                                             for k, (a, b) in diff.items())
