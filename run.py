#!/usr/bin/env python3
"""vinepaper's two commands; they need nothing but Python 3.11.

    python3 run.py results   # regenerate every notebook, figure and table into build/ and figures/
    python3 run.py test      # run the test suite

On first use (and whenever environment.lock changes) each creates .venv/ and installs environment.lock into it.
Arguments after the command go to `vinepaper results` or to pytest.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
LOCK = ROOT / "environment.lock"
PY = VENV / "bin" / "python"
STAMP = VENV / ".vinepaper-installed"


def _digest() -> str:
    h = hashlib.sha256()
    for f in (LOCK, ROOT / "pyproject.toml"):
        h.update(f.read_bytes())
    return h.hexdigest()


def ensure_env() -> None:
    if sys.version_info[:2] != (3, 11):
        sys.exit(f"vinepaper needs Python 3.11 (found {sys.version.split()[0]}): run it as python3.11 run.py ...")
    if not PY.exists():
        print(f"creating the virtual environment {VENV} ...", flush=True)
        venv.EnvBuilder(with_pip=True, clear=True).create(VENV)
    want = _digest()
    if not STAMP.exists() or STAMP.read_text() != want:
        print("installing environment.lock into .venv (first use only; a few minutes) ...", flush=True)
        pip = [str(PY), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
        subprocess.run([*pip, "-r", str(LOCK)], check=True, cwd=ROOT)
        subprocess.run([*pip, "--no-deps", "--no-build-isolation", "-e", str(ROOT)], check=True, cwd=ROOT)
        STAMP.write_text(want)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("results", "test"):
        print(__doc__)
        return 2
    ensure_env()
    cmd, rest = argv[0], argv[1:]
    env = dict(os.environ, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"), MPLBACKEND="Agg")
    if cmd == "test":
        # two pytest workers share the cores: one thread each (two trainings side by side with two threads each
        # were measured 9x slower each than with one; the suite's training tests behave the same)
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
            env.setdefault(var, "1")
        # a module whose tests share an expensive fixture (the smoke pipeline) is one xdist_group: one worker runs
        # the fixture once, the other takes the rest
        args = [str(PY), "-m", "pytest", "-n", "2", "--dist", "loadgroup", *rest]
    else:
        args = [str(PY), "-m", "vinepaper.experiments.cli", "results", *rest]
    return subprocess.run(args, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
