"""Every place vinepaper reads or writes, in one module (data, build, figures, runs)."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
ROOT = PACKAGE.parent
DATA = ROOT / "data"
FIGURES = ROOT / "figures"
BUILD = ROOT / "build"
NOTEBOOKS = ROOT / "notebooks"
RUNS = ROOT / "runs"
PRETRAINED = ROOT / "pretrained"
#: Where a notebook run by hand (JupyterLab, or papermill with its defaults) writes its figures and tables:
#: git-ignored scratch, so trying a notebook never changes a committed result. Only the pipeline writes FIGURES.
SCRATCH = BUILD / "interactive"

#: A finished run's policy: the weights acting needs, data only (vinepaper.agents.policyfile).
POLICY_FILE = "policy.safetensors"

#: Environment variable naming a local copy of the aerial passability map.
AERIAL_MAP_ENV = "VINEPAPER_AERIAL_MAP"
#: Where ``fetch_aerial_map`` keeps its download.
AERIAL_MAP_CACHE = DATA / "vineyard_passability.jpg"


def aerial_map_path() -> Path | None:
    """The local aerial map named by ``$VINEPAPER_AERIAL_MAP`` or already downloaded into ``data/``, else None.

    This never downloads; see :func:`vinepaper.sim.terrain.fetch_aerial_map` for that.
    """
    env = os.environ.get(AERIAL_MAP_ENV)
    if env:
        return Path(env).expanduser()
    return AERIAL_MAP_CACHE if AERIAL_MAP_CACHE.exists() else None


def figures_out(figures_dir=None) -> Path:
    """The folder a notebook writes its figures and tables to: ``figures_dir`` when one is given (the pipeline
    passes ``figures/``), else the scratch folder ``build/interactive/figures/``. Created if missing."""
    out = SCRATCH / "figures" if figures_dir is None else Path(figures_dir).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    return out
