"""Every place vinepaper reads or writes, in one module (data, build, figures, runs)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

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

    This never downloads; see :func:`vinepaper.sim.aerial.fetch_aerial_map` for that.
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


@dataclass(frozen=True, order=True)
class RunId:
    """One training run's identity: (profile, algorithm, seed), and everything named from it — its directory name
    ``<algo>-seed<seed>``, where it lives under ``runs/`` or ``pretrained/``, and how it is parsed back.

    >>> RunId("quick", "sac", 3).name
    'sac-seed3'
    >>> RunId.parse("quick", "td3_bc-seed10")
    RunId(profile='quick', algo='td3_bc', seed=10)
    """

    profile: str
    algo: str
    seed: int

    SEPARATOR: ClassVar[str] = "-seed"
    #: The learning-curve figure's file stem (notebook 04 writes it; the site and the captions read it)
    FIGURE_STEM: ClassVar[str] = "04_train_{profile}_{algo}_seed{seed}"
    #: A run directory's name as the pipeline's (Snakemake's) wildcards
    WILDCARDS: ClassVar[str] = "{algo}" + SEPARATOR + "{seed}"

    @property
    def name(self) -> str:
        """The run directory's name: ``<algo>-seed<seed>``."""
        return f"{self.algo}{self.SEPARATOR}{self.seed}"

    @property
    def label(self) -> str:
        """How tables, logs and the site name the run: the agent's label (:mod:`vinepaper.vocabulary`) and the
        seed, e.g. ``"SAC, seed 3"``."""
        from vinepaper.vocabulary import label

        return f"{label(self.algo)}, seed {self.seed}"

    @property
    def figure_stem(self) -> str:
        """The stem of the run's learning-curve figure (:data:`FIGURE_STEM`), e.g. ``"04_train_quick_sac_seed3"``."""
        return self.FIGURE_STEM.format(profile=self.profile, algo=self.algo, seed=self.seed)

    @property
    def flags(self) -> str:
        """The command-line flags that name the run: ``--algo <algo> --seed <seed> --profile <profile>``."""
        return f"--algo {self.algo} --seed {self.seed} --profile {self.profile}"

    @classmethod
    def glob(cls, algo: str = "*") -> str:
        """A glob pattern of run directories' names: ``<algo>-seed*`` (every algorithm's by default)."""
        return f"{algo}{cls.SEPARATOR}*"

    @classmethod
    def runs(cls, profile_dir, algo: str = "*") -> list[RunId]:
        """Every run under ``profile_dir`` (``<root>/<profile>/``) whose directory name parses (of ``algo``), sorted
        by algorithm and seed; other folders are not runs."""
        profile_dir = Path(profile_dir)
        out = []
        for d in profile_dir.glob(cls.glob(algo)):
            try:
                rid = cls.parse(profile_dir.name, d.name)
            except ValueError:
                continue
            if d.is_dir() and (algo == "*" or rid.algo == algo):
                out.append(rid)
        return sorted(out, key=lambda r: (r.algo, r.seed))

    def dir(self, runs_root=None) -> Path:
        """Where the run trains: ``<runs_root or runs/>/<profile>/<algo>-seed<seed>/``."""
        return Path(runs_root or RUNS) / self.profile / self.name

    def pretrained(self, root=None) -> Path:
        """Where the run is committed: ``<root or pretrained/>/<profile>/<algo>-seed<seed>/``."""
        return Path(root or PRETRAINED) / self.profile / self.name

    @classmethod
    def parse(cls, profile: str, name: str) -> RunId:
        """The run called ``name`` (``<algo>-seed<seed>``) under ``profile``; anything else is a ``ValueError``."""
        algo, sep, seed = str(name).rpartition(cls.SEPARATOR)
        if not (sep and algo and seed.isdigit()):
            raise ValueError(f"{name!r} is not a run's name: runs are named <algo>-seed<seed>, e.g. sac-seed0")
        return cls(profile, algo, int(seed))

    @classmethod
    def of(cls, run_dir) -> RunId:
        """The run whose directory is ``run_dir`` (``.../<profile>/<algo>-seed<seed>``)."""
        run_dir = Path(run_dir)
        return cls.parse(run_dir.parent.name, run_dir.name)
