"""Where a profile's runs are and which of them are evaluated: run names and paths (an agent of another profile,
``"<algo>@<profile>"``, lives in ``pretrained/<profile>/``), episode logs, and the discovery notebook 06 starts from.
Pure paths and pandas; no torch."""

from __future__ import annotations

from pathlib import Path

from vinepaper import vocabulary


def known_algos() -> tuple[str, ...]:
    """Every agent notebook 06 knows, in the order of its tables: the paper's three, the TD3 variant, the ablations
    and any registered one (:data:`vinepaper.vocabulary.ALGOS`, read now)."""
    return vocabulary.ALGOS


def run_name(algo: str, seed: int) -> str:
    from vinepaper.paths import RunId

    return RunId("", algo, seed).name


def split_agent(agent: str) -> tuple[str, str | None]:
    """``"ppo@paper"`` -> ``("ppo", "paper")``: an agent of another profile's committed runs, shown beside this
    profile's (Table 1's "PPO (paper protocol)"); ``"ppo"`` -> ``("ppo", None)``."""
    algo, _, profile = agent.partition("@")
    return algo, (profile or None)


def run_path(root, agent: str, seed: int) -> Path:
    """The run directory of ``agent``'s ``seed``: ``root/<algo>-seed<seed>/``, or for ``"<algo>@<profile>"`` the
    committed ``pretrained/<profile>/<algo>-seed<seed>/``."""
    from vinepaper import paths

    algo, profile = split_agent(agent)
    return (paths.PRETRAINED / profile if profile else Path(root)) / run_name(algo, seed)


def read_episodes(run):
    """The episode log of a run (``episodes.csv``: one row per finished training episode) as a DataFrame;
    a committed pretrained run keeps it as ``episodes.csv.gz``."""
    import pandas as pd

    run = Path(run)
    path = run / "episodes.csv"
    return pd.read_csv(path if path.exists() or not (run / "episodes.csv.gz").exists() else run / "episodes.csv.gz")


def evaluated(root, agent: str) -> list[int]:
    """The seeds of ``agent`` with an ``evaluation.json`` under ``root`` (``<algo>-seed<seed>/``; for
    ``"<algo>@<profile>"`` under ``pretrained/<profile>/``), sorted."""
    from vinepaper.paths import RunId

    algo, _ = split_agent(agent)
    root = run_path(root, agent, 0).parent
    return [r.seed for r in RunId.runs(root, algo) if (root / r.name / "evaluation.json").exists()]


def discover(profile: str, runs_dir=None, algos=None, seeds=None, beside=()):
    """Where notebook 06 reads its runs, and which: ``(root, {algo: [seeds]}, note)``.

    With ``runs_dir`` given, its ``<profile>/`` folder. Without, ``runs/<profile>/`` when it holds any evaluated
    run (04 and 05 run with their defaults put one there), else the committed ``pretrained/<profile>/``. ``algos``
    None: every known agent with an evaluated seed there. ``seeds`` None: each agent's evaluated seeds; a list
    or ``{algo: [...]}``: exactly those (a missing one is an error in :func:`collect`). ``beside``: other
    profiles' agents (``"<algo>@<profile>"``), each with every committed seed, after the profile's own.

    :raises FileNotFoundError: nothing evaluated for ``profile`` anywhere (naming where it looked, and the fix).
    """
    from vinepaper import paths

    if runs_dir is not None:
        roots = [Path(runs_dir).expanduser() / profile]
    else:
        roots = [paths.RUNS / profile, paths.PRETRAINED / profile]
    found = None
    for root in roots:
        have = {a: evaluated(root, a) for a in (algos or known_algos())}
        if any(have.values()):
            found = root, have
            break
    if found is None:
        raise FileNotFoundError(
            f"no evaluated runs of profile {profile!r} in {' or '.join(str(r) for r in roots)}: run notebooks 04 and "
            f"05 (or `vinepaper results --profile {profile}`), or pick a profile with committed runs (quick)")
    root, have = found
    algos = list(algos) if algos is not None else [a for a in known_algos() if have[a]]
    seed_map = seed_sets(algos, seeds) if seeds is not None else {a: have[a] for a in algos}
    where = "committed pretrained runs" if root == paths.PRETRAINED / profile else "runs"
    note = f"{where} in {root}: " + ", ".join(f"{a} seeds {seed_map[a]}" for a in algos)
    for extra in beside:  # every committed seed of another profile's agent (pretrained/<profile>/)
        seed_map[extra] = evaluated(root, extra)
        note += f"; {extra}: committed seeds {seed_map[extra]}"
    return root, seed_map, note


def set_apart(seed_map: dict, apart: dict | None) -> tuple[dict, dict, str]:
    """Seeds a setting was chosen on (``apart``: ``{"td3_bc": [0]}``), taken out of ``seed_map``: they are reported
    apart from the seeds that judge the setting. Returns ``(the seed map without them, {agent: the seeds set
    apart that it had}, a note saying so)``; ``seed_map`` itself is not changed."""
    kept = {a: list(s) for a, s in seed_map.items()}
    out, notes = {}, []
    for agent, seeds in (apart or {}).items():
        these = [s for s in kept.get(agent, []) if s in set(seeds)]
        if not these:
            continue
        out[agent] = these
        kept[agent] = [s for s in kept[agent] if s not in set(these)]
        notes.append(f"{agent}: seeds {these} reported apart (a setting was chosen on them)")
    return kept, out, "; ".join(notes)


def seed_sets(algos, seeds) -> dict[str, list[int]]:
    """``{algo: [seeds]}`` from one list for every agent or a dict per agent (missing agents: error)."""
    if isinstance(seeds, dict):
        missing = [a for a in algos if a not in seeds]
        if missing:
            raise ValueError(f"no seeds given for {', '.join(missing)}")
        return {a: [int(s) for s in seeds[a]] for a in algos}
    return {a: [int(s) for s in seeds] for a in algos}


def _pairs(algos, seeds):
    sets = seed_sets(algos, seeds)
    return [(a, s) for a in algos for s in sets[a]]
