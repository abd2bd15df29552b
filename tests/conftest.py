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
