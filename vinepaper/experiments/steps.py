"""What each step of the results pipeline reads, and whether a result is current: by content, never by time.

A result (a run's ``evaluation.json``, its ``benchmark.csv.gz``) records in its provenance a digest of every
file its step read (:func:`input_hashes`: the library modules whose numbers it reports, by their code without
comments or docstrings; the data files and the policy it drove, by their bytes) and the map. The result is
**current** when each recorded digest equals that file's now (:func:`out_of_date`). Modification times play no
part: a fresh clone, a ``touch`` or a copy changes nothing, nor does a comment; an edit to the code of one of the
files makes exactly the results that read it out of date, and the message names the file.

The pipeline (``workflow/Snakefile``) installs a committed result when it is current
(:func:`vinepaper.experiments.currency.committed_result_state`), and re-derives it (train ->
evaluate -> benchmark, training being an install of the committed weights) when it is not. Inside one checkout
the pipeline's own steps are re-run on a change of their inputs' content (a ``params`` digest, :func:`digest`).
A behaviour-preserving change to a listed module makes every result out of date; ``vinepaper verify --all
--restamp`` re-derives them and, where every number is the same, records the new digests; a file a step comes to
read that its results did not record is recorded from git history where it was the same then (``--from-history``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from vinepaper import paths

#: The closed-loop protocol every step that drives a policy reads: the dynamics, the MDP, the maps, the metrics, and
#: the policy as it acts (its network built from the file's settings, in float64), package-relative. The tensor file
#: reader (``agents/savefile.py``) is not among them: it returns the saved tensors bit for bit, each checked against
#: its recorded sha256, or refuses the file; the file's own hash is an input.
_PROTOCOL = ("sim/robot.py", "sim/mdp.py", "sim/_kernels.py", "sim/passability.py", "sim/terrain.py", "sim/layout.py",
             "sim/scenarios.py", "sim/world.py", "sim/metrics.py", "sim/trace.py", "agents/exact.py",
             "agents/policyfile.py")

#: The benchmark's leg protocol besides it: the leg loop, the scenario sets and the benchmark's scenarios, the hybrid's
#: weighted A* (an agent's legs; the agent-free controllers' own modules are their step's).
_LEGS = ("experiments/benchmark.py", "experiments/evaluation.py", "experiments/scenariosets.py", "sim/benchmark.py",
         "sim/split.py", "planners/base.py", "planners/astar.py", *_PROTOCOL)


#: What a path-conditioned agent's policy reads besides (``agents.registry.AgentSpec.path``): its path and the
#: tracker's step (:class:`vinepaper.agents.pathfollow.PathPolicy`), weighted A*. Inputs of its results only.
_PATH_AGENT = ("agents/pathfollow.py", "planners/tracking.py", "planners/astar.py", "planners/base.py")


@dataclass(frozen=True)
class Step:
    """One result-producing step: the package modules (``code``, relative to ``vinepaper/``) and the data files
    (relative to ``data/``) it reads, besides the policy file."""

    name: str
    code: tuple[str, ...]
    data: tuple[str, ...]


STEPS = {
    "evaluate": Step("evaluate", ("experiments/evaluation.py", *_PROTOCOL), ("scenarios.json",)),
    "benchmark": Step("benchmark", ("experiments/benchmarkrun.py", *_LEGS), ("benchmark.json", "scenarios.json")),
    "perturb": Step("perturb", ("experiments/perturbed.py", "experiments/evaluation.py", *_PROTOCOL),
                    ("scenarios.json",)),
    "crops": Step("crops", ("experiments/crops.py", "sim/crops.py", "sim/split.py", "experiments/evaluation.py",
                            *_PROTOCOL), ("scenarios.json",)),
    "validate": Step("validate", ("experiments/validation.py", "sim/validation.py", "sim/tasks.py", *_LEGS),
                     ("scenarios.json",)),
    # the agent-free controllers' tables (MPPI's: its settings chosen on the validation legs, then the benchmark)
    "controllers": Step("controllers", ("experiments/controllers.py", "experiments/controllertables.py",
                                        "experiments/choice.py", "experiments/validation.py", "planners/mppi.py",
                                        "planners/tracking.py", "planners/following.py", "sim/validation.py",
                                        "sim/tasks.py", *_LEGS),
                        ("benchmark.json", "scenarios.json")),
    # a path agent's fallback switch: its threshold chosen on the validation legs, then the benchmark
    "fallback": Step("fallback", ("experiments/fallback.py", "agents/fallback.py", "experiments/choice.py",
                                  "experiments/validation.py", "sim/validation.py", "sim/tasks.py", *_LEGS),
                     ("benchmark.json", "scenarios.json")),
    "fresh": Step("fresh", ("experiments/fresh.py", "experiments/evaluation.py", "sim/tasks.py", "sim/benchmark.py",
                            "sim/split.py", *_PROTOCOL), ("scenarios.json",)),
}
#: The table each step writes beside a run whose rows record its inputs (the evaluation records them in its JSON).
TABLES = {"benchmark": "benchmark.csv.gz", "perturb": "perturbed.csv.gz", "crops": "crops.csv.gz",
          "validate": "validation.csv.gz", "fresh": "fresh.csv.gz", "fallback": "fallback.csv.gz"}


def code_digest(source: str) -> str:
    """sha256 of a Python module's code: its syntax tree without docstrings (``ast.dump``), so comments,
    docstrings and layout are not content, and editing them makes no result out of date. (The tree's form is
    Python 3.11's, the version vinepaper runs on.)"""
    import ast

    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


def content_digest(data: bytes, name: str) -> str:
    """What a step's record holds for one input file: :func:`code_digest` for a ``.py`` module, else the sha256 of
    its bytes."""
    return code_digest(data.decode("utf-8")) if name.endswith(".py") else hashlib.sha256(data).hexdigest()


@lru_cache(maxsize=512)
def _digest(path: str, size: int, mtime_ns: int) -> str:  # size and time only key the cache, never the answer
    if path.endswith(".py"):
        return content_digest(Path(path).read_bytes(), path)
    from vinepaper.provenance import sha256_file

    return sha256_file(path)


def file_digest(path) -> str:
    """The content digest of a file (:func:`content_digest`; cached per process while its size and time stay the
    same)."""
    st = Path(path).stat()
    return _digest(str(path), st.st_size, st.st_mtime_ns)


def step(name: str) -> Step:
    try:
        return STEPS[name]
    except KeyError:
        raise ValueError(f"unknown pipeline step {name!r}: one of {', '.join(STEPS)}") from None


def input_files(name: str, *, code_root=None, data_root=None, path_agent: bool = False) -> dict[str, Path]:
    """``{recorded name: path}`` of the files step ``name`` reads besides the policy: ``vinepaper/<module>`` under
    ``code_root`` (default: the installed package; the pipeline's tests point it at a copy) and ``data/<file>``;
    with ``path_agent``, what a path-conditioned agent's policy reads too."""
    s = step(name)
    code_root, data_root = Path(code_root or paths.PACKAGE), Path(data_root or paths.DATA)
    code = (*s.code, *(m for m in _PATH_AGENT if m not in s.code)) if path_agent and name != "controllers" else s.code
    return {**{f"vinepaper/{m}": code_root / m for m in code}, **{f"data/{d}": data_root / d for d in s.data}}


def _path_agent(policy) -> bool:
    """Whether ``policy`` (``<profile>/<algo>-seed<N>/policy.safetensors``) is a path-conditioned agent's."""
    from vinepaper.agents.registry import AGENTS

    try:
        algo = paths.RunId.of(Path(policy).parent).algo
    except ValueError:
        return False
    return algo in AGENTS and AGENTS[algo].path is not None


def input_hashes(name: str, policy=None, *, code_root=None, data_root=None) -> dict[str, str]:
    """What a result of step ``name`` records: ``{recorded name: sha256}`` of each file it reads, with the
    ``policy`` file's as ``"policy"`` (a path-conditioned agent's results read its path's modules too).

    :raises FileNotFoundError: a listed file is missing (naming it).
    """
    out = {}
    files = input_files(name, code_root=code_root, data_root=data_root,
                        path_agent=policy is not None and _path_agent(policy))
    for key, path in files.items():
        if not path.is_file():
            raise FileNotFoundError(f"step {name!r} reads {key}, which is missing at {path}")
        out[key] = file_digest(path)
    if policy is not None:
        out["policy"] = file_digest(policy)
    return dict(sorted(out.items()))


def digest(hashes: dict[str, str]) -> str:
    """One sha256 over a ``{name: sha256}`` map (order-free): what a Snakemake ``params`` compares."""
    return hashlib.sha256(json.dumps(hashes, sort_keys=True).encode()).hexdigest()


def out_of_date(recorded: dict | None, current: dict[str, str], *, map_name: str | None = None,
                map_sha256: str | None = None) -> str | None:
    """Why a result whose provenance is ``recorded`` is out of date against the ``current`` input hashes (and the
    map it should be on), or None when it is current.

    ``recorded`` is the result's provenance (:func:`vinepaper.provenance.stamp` with ``inputs``)."""
    if not recorded:
        return "it records no provenance"
    inputs = recorded.get("inputs")
    if not isinstance(inputs, dict):
        return "it records no input hashes"
    if map_name is not None and recorded.get("map") not in (None, map_name):
        return f"it was computed on the {recorded.get('map')} map, not the {map_name} one"
    if map_sha256 is not None and recorded.get("map_sha256") != map_sha256:
        return "its map's content differs"
    # a file the step no longer reads does not matter; a file it reads that the result did not record does
    changed = sorted(k for k in current if inputs.get(k) != current[k])
    if changed:
        return f"{', '.join(changed)} changed since it was computed"
    return None


def recorded_inputs_of_legs(table) -> dict | None:
    """The provenance a leg table (``benchmark.csv.gz``; the perturbed rollouts' ``perturbed.csv.gz`` alike)
    records, as :func:`out_of_date` reads it: its rows'
    ``inputs``, ``map`` and ``map_sha256`` (None when the rows disagree or record none)."""
    if table is None or "inputs" not in table or table["inputs"].nunique() != 1:
        return None
    row = table.iloc[0]
    try:
        inputs = json.loads(row["inputs"])
    except (TypeError, ValueError):
        return None
    return {"inputs": inputs, "map": row.get("map"), "map_sha256": row.get("map_sha256")}
