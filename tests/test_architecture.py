"""The rooms stay apart: which part of vinepaper may import which, checked on the source (every import, also
those inside functions), and which entry points must not pull in torch (docs/architecture.md)."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from vinepaper import paths

PKG = paths.PACKAGE
BASE = {"vinepaper", "vinepaper.config", "vinepaper.io", "vinepaper.limits", "vinepaper.measurements",
        "vinepaper.paths", "vinepaper.provenance", "vinepaper.vocabulary"}
#: room -> the rooms (besides itself and the base modules) it may import
ALLOWED = {
    "sim": set(),
    "planners": {"sim"},
    "agents": {"sim", "planners"},  # the warm-up's demonstrator drives the planners' W-A* + tracker
    "analysis": {"sim"},
    "experiments": {"sim", "planners", "agents", "analysis", "profiles"},
    "profiles": {"agents.registry", "sim.mdp"},  # sim.mdp inside a function: the reward settings, when asked
}
NO_TORCH = ("sim", "planners", "analysis")
#: what the package itself re-exports from the rooms, imported lazily (in its module ``__getattr__``), so that
#: ``import vinepaper`` stays cheap: the one-liner ``vinepaper.load_pretrained("sac", seed=0)``
FACADE = {"vinepaper.experiments.pretrained"}
HEAVY = ("torch", "stable_baselines3", "sb3_contrib")


def _module(path: Path, pkg: Path = PKG) -> str:
    rel = path.relative_to(pkg.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_base(module: str) -> bool:
    return module == "vinepaper" or any(module == b or module.startswith(b + ".") for b in BASE - {"vinepaper"})


def _room(module: str) -> str | None:
    parts = module.split(".")
    if _is_base(module) or len(parts) < 2:
        return None
    is_module = (PKG / parts[1]).is_dir() or (PKG / f"{parts[1]}.py").exists()
    return parts[1] if is_module else None  # else an attribute of the package (vinepaper.__version__)


def _imports(path: Path, module: str | None = None):
    """Every module ``path`` imports (absolute names; relative imports resolved), with its line; ``module``: the
    module's name (default: from its place in the package)."""
    tree = ast.parse(path.read_text())
    module = module or _module(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod, node.lineno
            for alias in node.names:  # from vinepaper import sim -> vinepaper.sim
                yield f"{mod}.{alias.name}", node.lineno


SOURCES = sorted(PKG.rglob("*.py"))


def test_every_module_lives_in_a_room_or_the_base():
    loose = [_module(p) for p in SOURCES if _room(_module(p)) is None and not _is_base(_module(p))]
    assert loose == []
    rooms = {_room(_module(p)) for p in SOURCES} - {None}
    assert rooms == set(ALLOWED), rooms


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: _module(p))
def test_imports_point_down(path, module=None):
    module = module or _module(path)
    me = _room(module)
    if me is None:  # the base imports nothing of vinepaper but itself (the package: its lazy facade too)
        facade = FACADE if module == "vinepaper" else set()
        bad = [(m, n) for m, n in _imports(path, module) if m.startswith("vinepaper.") and _room(m) is not None
               and m not in facade and m.rsplit(".", 1)[0] not in facade]
        assert bad == [], f"{module} (base) imports {bad}"
        return
    allowed = ALLOWED[me] | {me}
    bad = []
    for mod, line in _imports(path, module):
        if not mod.startswith("vinepaper.") or _is_base(mod):
            continue
        target = _room(mod)
        if target is None:  # an attribute of the package itself
            continue
        sub = ".".join(mod.split(".")[1:3])
        if target not in allowed and sub not in allowed:
            bad.append(f"line {line}: {mod}")
    assert bad == [], f"{module} ({me}) may import only {sorted(allowed)} and the base; found {bad}"


@pytest.mark.parametrize("room", NO_TORCH)
def test_no_torch_below_the_agents(room):
    bad = [f"{_module(p)} line {n}: {m}" for p in (PKG / room).rglob("*.py") for m, n in _imports(p)
           if m.split(".")[0] in HEAVY]
    assert bad == []


def test_the_import_rules_catch_a_violation(tmp_path):
    """The checker itself: a sim module importing the agents is reported (the probe is written outside the
    package and checked under a sim module's name)."""
    fake = tmp_path / "_probe_violation.py"
    fake.write_text("def f():\n    from vinepaper.agents import registry\n")
    with pytest.raises(AssertionError, match="line 2: vinepaper.agents"):
        test_imports_point_down(fake, module="vinepaper.sim._probe_violation")
    fake.write_text("def f():\n    from vinepaper.sim import mdp\n")
    test_imports_point_down(fake, module="vinepaper.planners._probe_fine")  # planners may import sim


@pytest.mark.parametrize("code", [
    "from vinepaper.profiles import load_profile; load_profile('quick').budget('sac')",
    "from vinepaper.analysis import results, paper, stats, tables",
    "from vinepaper.sim import trace, env, world, mdp",
    "from vinepaper.agents.registry import ALGOS, agent_spec; agent_spec('td3')",
    "import vinepaper.planners, vinepaper.planners.baselines, vinepaper.planners.querycost",
])
def test_reading_profiles_and_results_does_not_import_torch(code):
    probe = f"{code}\nimport sys, json; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, cwd=paths.ROOT)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_the_facade_is_lazy():
    """``import vinepaper`` imports none of the rooms its facade re-exports (nor torch)."""
    code = ("import sys, vinepaper; bad = [m for m in sys.modules if m.startswith('vinepaper.experiments') "
            "or m in ('torch', 'stable_baselines3')]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


#: Module cycles still in the graph, each with why it stays for now (the list can only shrink: a cycle not listed
#: fails, and so does a listed one that is gone). None is left.
PENDING_CYCLES: set[frozenset] = set()


def _cycles(sources: dict[str, Path]) -> set[frozenset]:
    """The strongly connected components of more than one module in the import graph of ``sources`` (module name ->
    file), every import counted, also those inside functions."""
    graph = {}
    for mod, path in sources.items():
        deps = set()
        for imp, _ in _imports(path, mod):
            parts = imp.split(".")
            for k in range(len(parts), 1, -1):  # the longest prefix that is one of the modules
                if ".".join(parts[:k]) in sources:
                    deps.add(".".join(parts[:k]))
                    break
        graph[mod] = deps - {mod}
    index, low, stack, on, out = {}, {}, [], set(), set()

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(frozenset(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_between_modules():
    """No module imports, directly or through others, a module that imports it back (the rooms' rule above keeps
    rooms apart; this keeps the modules of one room in an order too)."""
    sources = {m: p for p in SOURCES if (m := _module(p)) != "vinepaper"}
    found = _cycles(sources)
    assert found - PENDING_CYCLES == set(), f"import cycles: {[sorted(c) for c in found - PENDING_CYCLES]}"
    assert PENDING_CYCLES - found == set(), f"gone, take them off PENDING_CYCLES: {PENDING_CYCLES - found}"


def test_the_cycle_checker_finds_a_cycle_through_a_function_import(tmp_path):
    a, b, c = tmp_path / "a.py", tmp_path / "b.py", tmp_path / "c.py"
    a.write_text("from vinepaper.x import b\n")
    b.write_text("def f():\n    from vinepaper.x.c import g\n")
    c.write_text("import vinepaper.x.a\n")
    mods = {"vinepaper.x.a": a, "vinepaper.x.b": b, "vinepaper.x.c": c}
    assert _cycles(mods) == {frozenset(mods)}
    c.write_text("import json\n")
    assert _cycles(mods) == set()


def test_the_profile_example_of_the_architecture_page_loads(tmp_path):
    """docs/architecture.md's example profile is one ``load_profile`` accepts (its keys are the schema's)."""
    import re

    from vinepaper.profiles import load_profile

    page = (paths.ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```json\n(.*?)```", page, re.S).group(1)
    f = tmp_path / "profiles.json"
    f.write_text("{" + block.strip() + "}")
    name = next(iter(json.loads(f.read_text())))
    prof = load_profile(name, f)
    assert tuple(prof.seeds) == (0, 1, 2) and prof.budget("sac").hyper["learning_rate"] == 3e-5
