"""Regenerate every result: execute the notebooks with papermill, writing figures to ``figures/``.

Each notebook receives the parameters it declares in its ``parameters`` cell (others are not passed). The
executed copy is written to ``build/notebooks/`` atomically, so an interrupted run never leaves a half-written
notebook where a finished one was.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from . import paths

NOTEBOOKS = ("01_robot_model", "02_mdp", "03_baselines")


def notebook_parameters(path: Path) -> dict:
    """The parameters a notebook declares (name -> inferred default), from its ``parameters`` cell."""
    import papermill as pm

    return pm.inspect_notebook(str(path))


def resolve_map(prefer: str = "auto", *, download: bool = True, log=print) -> str:
    """``"aerial"`` when the aerial map is (or can be made) available, else ``"synthetic"``, saying why."""
    from .terrain import AerialMapUnavailable, MapError, fetch_aerial_map

    if prefer == "synthetic":
        return "synthetic"
    local = paths.aerial_map_path()
    if local is not None and local.exists():
        return "aerial"
    if download:
        try:
            path = fetch_aerial_map()
            log(f"aerial map: {path}")
            return "aerial"
        except (AerialMapUnavailable, MapError) as exc:
            if prefer == "aerial":
                raise
            log(f"NOTE: {exc}\nNOTE: every notebook and figure of this run uses a SYNTHETIC vineyard instead.")
    return "synthetic"


def run_notebooks(names=NOTEBOOKS, *, parameters: dict | None = None, build_dir: Path | None = None,
                  figures_dir: Path | None = None, map: str = "auto", download: bool = True,
                  log=print) -> list[Path]:
    """Execute ``names`` (notebook stems in ``notebooks/``) in order; return the executed copies' paths.

    :param parameters: extra papermill parameters, passed to each notebook that declares them.
    :param map: ``"auto"``, ``"aerial"`` or ``"synthetic"``; resolved once for all notebooks.
    """
    import papermill as pm

    build_dir = Path(build_dir or paths.BUILD / "notebooks")
    figures_dir = Path(figures_dir or paths.FIGURES).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    resolved = resolve_map(map, download=download, log=log)
    common = {"figures_dir": str(figures_dir), "map": resolved, **(parameters or {})}
    out = []
    for k, name in enumerate(names, 1):
        src = paths.NOTEBOOKS / f"{name}.ipynb"
        if not src.exists():
            raise FileNotFoundError(f"no notebook {src}; known: {', '.join(NOTEBOOKS)}")
        declared = notebook_parameters(src)
        params = {key: value for key, value in common.items() if key in declared}
        dst = build_dir / f"{name}.ipynb"
        tmp = build_dir / f".{name}.partial.ipynb"
        log(f"[{k}/{len(names)}] {name} {params}")
        t0 = time.perf_counter()
        pm.execute_notebook(str(src), str(tmp), parameters=params, cwd=str(paths.NOTEBOOKS),
                            progress_bar=sys.stderr.isatty(), kernel_name="python3")
        os.replace(tmp, dst)
        log(f"    done in {time.perf_counter() - t0:.1f} s -> {dst}")
        out.append(dst)
    return out
