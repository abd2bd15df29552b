import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED_MAP = ROOT.parent / "shared" / "data" / "vineyard_passability.jpg"


def _aerial_path() -> Path | None:
    env = os.environ.get("VINEPAPER_AERIAL_MAP")
    for cand in (env, ROOT / "data" / "vineyard_passability.jpg", SHARED_MAP):
        if cand and Path(cand).exists():
            return Path(cand)
    return None


AERIAL = _aerial_path()
if AERIAL is not None:
    # make vinepaper's own lookup find it too (never downloads in tests)
    os.environ.setdefault("VINEPAPER_AERIAL_MAP", str(AERIAL))


@pytest.fixture(scope="session")
def aerial_path() -> Path:
    """The aerial map; a test that needs it skips without it, but fails where it is expected: when
    ``$VINEPAPER_AERIAL_MAP`` names a file that is not there (``.ci/run`` sets it where the map exists)."""
    want = os.environ.get("VINEPAPER_AERIAL_MAP")
    if want and not Path(want).exists():
        pytest.fail(f"VINEPAPER_AERIAL_MAP={want} does not exist: the aerial-map tests were expected to run; "
                    "point it at a copy of the map, or unset it to skip them")
    if AERIAL is None:
        pytest.skip("aerial map not available: set VINEPAPER_AERIAL_MAP to a local copy")
    return AERIAL


@pytest.fixture(scope="session")
def aerial(aerial_path):
    from vinepaper.sim.terrain import load_passability

    return load_passability(aerial_path)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def make_clean_clone(dest: Path) -> Path:
    """A copy of the repository as a clean clone would have it (tracked and not-ignored files of the working
    tree), committed into a fresh git repository, so ``git status`` there shows what a run changed."""
    import shutil
    import subprocess

    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run([*git, "init", "-q"], cwd=dest, check=True)
    subprocess.run([*git, "add", "-A"], cwd=dest, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "clone"], cwd=dest, check=True)
    return dest


def clone_env(clone: Path, **extra) -> dict:
    """The environment of a new user's shell in ``clone``: its package first on the path, no aerial map (nothing
    downloads offline), and no MPLBACKEND (JupyterLab's kernels draw inline)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VINEPAPER_AERIAL_MAP", "MPLBACKEND")}
    env.update(PYTHONPATH=str(clone), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1", **extra)
    return env


PACKAGE = ROOT / "vinepaper"


def _package_files() -> dict[str, tuple[int, int]]:
    """Every file under ``vinepaper/`` but compiled bytecode: (size, mtime in ns) by path."""
    return {str(p.relative_to(PACKAGE)): (p.stat().st_size, p.stat().st_mtime_ns) for p in PACKAGE.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


def _content(rel: str) -> bytes | None:
    path = PACKAGE / rel
    return path.read_bytes() if path.is_file() else None


@pytest.fixture(scope="session", autouse=True)
def no_test_writes_into_the_package():
    """The suite leaves the package as it found it: no test adds, changes or removes a file under ``vinepaper/``
    (a probe or a result written there would ship with the package or hide in a clone's diff). A file whose time
    stamp moved but whose bytes did not is not a change."""
    before = _package_files()
    saved = {k: _content(k) for k in before}
    yield
    after = _package_files()
    changed = sorted(k for k in before.keys() | after.keys()
                     if before.get(k) != after.get(k) and (k not in saved or saved[k] != _content(k)))
    assert not changed, (f"files under vinepaper/ changed during the test run (by a test, or by an edit while it "
                         f"ran; a test writes under tmp_path instead): {changed[:10]}")
