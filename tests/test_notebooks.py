"""Notebooks: each jupytext script and its .ipynb hold the same cells, parameters come first, and every
notebook executes under papermill at small parameters, writing its figures."""

import ast
from pathlib import Path

import jupytext
import nbformat
import pytest

from vinepaper import paths
from vinepaper.experiments import pipeline

NB_DIR = paths.NOTEBOOKS
SCRIPTS = sorted(NB_DIR.glob("*.py"))
SMALL = {"02_mdp": {"n_random_episodes": 12, "n_robots": 4}}


def _cells(nb):
    return [(c.cell_type, c.source.strip(), tuple(c.metadata.get("tags", ()))) for c in nb.cells]


def test_every_pipeline_notebook_has_a_script():
    assert {p.stem for p in SCRIPTS} == set(pipeline.NOTEBOOKS)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_script_and_ipynb_in_sync(script):
    ipynb = script.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} missing: run `jupytext --sync {script.name}`"
    from_py = jupytext.read(script)
    from_nb = nbformat.read(ipynb, as_version=4)
    assert _cells(from_py) == _cells(from_nb), (
        f"{script.name} and {ipynb.name} differ: run `jupytext --sync notebooks/{script.name}`"
    )
    assert from_nb.metadata.get("jupytext", {}).get("formats") == "ipynb,py:percent"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_parameters_cell_first_and_complete(script):
    nb = jupytext.read(script)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert "parameters" in code[0].metadata.get("tags", []), "the first code cell must be tagged parameters"
    tree = ast.parse(code[0].source)
    assert all(isinstance(node, ast.Assign) for node in tree.body), "the parameters cell only assigns"
    names = {t.id for node in tree.body for t in node.targets}
    assert {"figures_dir"} <= names
    # no later cell re-assigns a parameter (derived values get new names)
    for cell in code[1:]:
        for node in ast.walk(ast.parse(cell.source)):
            if isinstance(node, ast.Assign):
                for t in node.targets:
                    assert not (isinstance(t, ast.Name) and t.id in names), f"{t.id} is re-assigned"


# Every notebook is executed by the smoke pipeline (tests/test_pipeline.py) with the smoke profile's small
# parameters (data/profiles.json "notebooks"); here: the aerial map, and what a bad parameter gets.


@pytest.mark.slow
def test_mdp_notebook_on_the_aerial_map(tmp_path, aerial_path):
    figs = tmp_path / "figures"
    out = pipeline.execute(NB_DIR / "02_mdp.ipynb", tmp_path / "02_mdp.ipynb",
                           {**SMALL["02_mdp"], "map_source": "aerial", "figures_dir": str(figs)}, log=lambda *a: None)
    nb = nbformat.read(out, as_version=4)
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert {"fig1_map.png", "fig2_window_hitbox.png", "02_reward_terms.png", "02_random_episodes.png"} <= {
        p.name for p in figs.glob("*.png")}
    assert not list(tmp_path.glob(".*partial*"))  # the partial copy was renamed


def test_unknown_notebook_parameter_is_named(tmp_path):
    with pytest.raises(ValueError, match="no parameter.*n_robtos.*declares"):
        pipeline.execute(NB_DIR / "02_mdp.ipynb", tmp_path / "x.ipynb", {"n_robtos": 3})


def test_smoke_profile_parameters_exist_in_their_notebooks():
    from vinepaper.profiles import load_profile

    for name, params in load_profile("smoke").notebooks.items():
        assert set(params) <= set(pipeline.notebook_parameters(NB_DIR / f"{name}.ipynb")), name


def test_resolve_map_without_the_aerial_map(monkeypatch, tmp_path):
    from vinepaper.sim.terrain import resolve_map

    monkeypatch.delenv("VINEPAPER_AERIAL_MAP", raising=False)
    monkeypatch.setattr(paths, "AERIAL_MAP_CACHE", Path(tmp_path / "absent.jpg"))
    said = []
    assert resolve_map("auto", download=False, log=said.append) == "synthetic"
    assert len(said) == 1 and "SYNTHETIC" in said[0] and "VINEPAPER_AERIAL_MAP" in said[0]
    assert resolve_map("synthetic", log=said.append) == "synthetic" and len(said) == 1  # nothing to say
    with pytest.warns(UserWarning, match="using a synthetic vineyard"):
        assert resolve_map("auto") == "synthetic"  # no log given: a warning
    assert resolve_map("aerial") == "aerial"  # without download, the loader raises and says where to put it
    with pytest.raises(ValueError, match="unknown map 'aeriall': use one of auto, aerial, synthetic"):
        resolve_map("aeriall")
    monkeypatch.setenv("VINEPAPER_AERIAL_MAP", str(tmp_path / "here.jpg"))
    (tmp_path / "here.jpg").write_bytes(b"x")
    assert resolve_map("auto", log=said.append) == "aerial" and len(said) == 1


@pytest.mark.slow
def test_notebooks_with_their_defaults_leave_a_clean_clone_clean(tmp_path):
    """Every notebook run as a user would (papermill with its defaults, from notebooks/, in a clean clone, no
    aerial map) writes to build/interactive/, never to a committed file; 04 -> 05 -> 06 chain with their
    defaults (06 summarises the run 04 trained and 05 evaluated); and the executed copies keep their figures."""
    import subprocess
    import sys

    from conftest import clone_env, make_clean_clone

    clone = make_clean_clone(tmp_path / "clone")
    env = clone_env(clone)
    images = {}
    for script in SCRIPTS:
        out = tmp_path / f"{script.stem}.ipynb"
        r = subprocess.run([sys.executable, "-m", "papermill", f"{script.stem}.ipynb", str(out), "-k", "python3",
                            "--log-level", "ERROR"], cwd=clone / "notebooks", env=env, capture_output=True,
                           text=True, timeout=900)
        assert r.returncode == 0, (script.stem, r.stdout[-2000:], r.stderr[-3000:])
        nb = nbformat.read(out, as_version=4)
        images[script.stem] = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True).stdout
    assert status == "", f"a notebook with its defaults changed the clone:\n{status}"
    scratch = clone / "build" / "interactive" / "figures"
    assert {"01_step_responses.png", "fig1_map.png", "03_planned_routes.png", "table1.md"} <= {
        p.name for p in scratch.iterdir()}
    assert (clone / "runs" / "smoke" / "ppo-seed0" / "evaluation.json").exists()  # 04 trained, 05 evaluated
    assert "ppo" in (scratch / "table1.md").read_text().lower()  # and 06 summarised that run
    assert all(n > 0 for n in images.values()), images
