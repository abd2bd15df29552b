"""``vinepaper verify`` for the agent-free controllers' committed tables (MPPI's, ``pretrained/controllers/``): checked
with the README's profile (:data:`CONTROLLERS_WITH`), a sample of legs driven again (every leg with ``--all``)."""

from __future__ import annotations

import json

from vinepaper import paths
from vinepaper.experiments.compare import Check, csv_roundtrip, first_difference, normal

#: The profile whose verification also re-derives the agent-free controllers' committed tables (the README's)
CONTROLLERS_WITH = "quick"


def verify_controllers(world, *, all_legs: bool = False) -> list[Check]:
    """Each committed controller's benchmark table (:func:`vinepaper.experiments.controllers.table_file`): a
    sample of its legs (the quickest finished scenario of each kind; every leg with ``all_legs``) driven again with
    the settings it records, every compared column the same (the times are measurements)."""
    import pandas as pd

    from vinepaper.experiments import benchmark as eb
    from vinepaper.experiments import controllers as ct
    from vinepaper.experiments import controllertables

    checks = []
    for name in (n for n, c in ct.CONTROLLERS.items() if c.committed):
        f = ct.table_file(name, "benchmark")
        rel = str(f.relative_to(paths.ROOT)) if f.is_relative_to(paths.ROOT) else str(f)
        fix = f"drive it again: vinepaper controllers --name {name}"
        if not f.exists():
            checks.append(Check(rel, "missing", fix))
            continue
        table = pd.read_csv(f, dtype={"scenario": str})
        per = table.groupby(["kind", "scenario"], sort=False).agg(done=("finished", "all"), steps=("n_steps", "sum"))
        names = set(table["scenario"]) if all_legs else set(
            per[per["done"]].sort_values("steps").groupby(level="kind").head(1).index.get_level_values("scenario"))
        scenarios = [s for s in eb.scenarios_for(world) if s.name in names]
        cols = [c for c in ct.COLUMNS if c != "settings"]
        settings = json.loads(table["settings"].iloc[0])
        new = csv_roundtrip(pd.DataFrame(controllertables.drive(name, scenarios, settings)))[cols]
        old = table[table["scenario"].isin(names)][cols].reset_index(drop=True)
        diff = next((d for i in range(min(len(old), len(new)))
                     if (d := first_difference(normal(old.iloc[i].to_dict()), normal(new.iloc[i].to_dict())))),
                    None) if len(old) == len(new) else f"{len(old)} legs committed, {len(new)} driven"
        scope = "every leg" if all_legs else ", ".join(sorted(names))
        checks.append(Check(rel, "differs", f"{diff}; {fix}") if diff else
                      Check(rel, "same", f"{len(new)} legs re-driven ({scope})"))
    return checks
