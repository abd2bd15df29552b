"""Regenerate every result: a Snakemake workflow (``workflow/Snakefile``) whose every step is a papermill
execution of one notebook with its parameters, keeping the executed copy.

The DAG: ``robot_model`` (01), ``mdp`` (02), ``baselines`` (03), ``train[algo, seed]`` (04) ->
``evaluate[algo, seed]`` (05) -> ``results`` (06). Snakemake reruns only what is missing or out of date, so an
interrupted regeneration continues where it stopped; training steps also resume from their checkpoints.

Each executed notebook is written to a temporary name and renamed when it finished, so an interrupted step
never leaves a half-written notebook where a finished one was.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from vinepaper import paths
from vinepaper.io import atomic_write

NOTEBOOKS = ("01_robot_model", "02_mdp", "03_baselines", "04_train", "05_evaluate", "06_results")
SNAKEFILE = paths.ROOT / "workflow" / "Snakefile"


def notebook_parameters(path: Path) -> dict:
    """The parameters a notebook declares (name -> inferred default), from its ``parameters`` cell."""
    import papermill as pm

    return pm.inspect_notebook(str(path))


def execute(src, dst, parameters: dict | None = None, *, log=print) -> Path:
    """Execute notebook ``src`` with papermill into ``dst`` (atomically) with ``parameters``.

    :raises ValueError: naming a parameter the notebook does not declare, and those it does.
    """
    import papermill as pm

    src, dst = Path(src), Path(dst)
    if not src.exists():
        raise FileNotFoundError(f"no notebook {src}; known: {', '.join(NOTEBOOKS)}")
    declared = notebook_parameters(src)
    unknown = sorted(set(parameters or {}) - set(declared))
    if unknown:
        raise ValueError(f"{src.name} has no parameter(s) {', '.join(unknown)}; it declares {', '.join(declared)}")
    dst.parent.mkdir(parents=True, exist_ok=True)
    log(f"{src.stem} {parameters or {}}")
    t0 = time.perf_counter()
    atomic_write(dst, lambda tmp: pm.execute_notebook(str(src), str(tmp), parameters=parameters or {},
                                                      cwd=str(src.parent), progress_bar=False,
                                                      kernel_name="python3"))
    log(f"    done in {time.perf_counter() - t0:.1f} s -> {dst}")
    return dst


def _value(text: str):
    """A ``-p`` value from the command line: JSON where it parses (numbers, true/false/null, lists), else text."""
    import json

    low = text.strip()
    if low in ("True", "False", "None"):
        return {"True": True, "False": False, "None": None}[low]
    try:
        return json.loads(low)
    except ValueError:
        return text


def snakemake_command(*, profile: str = "quick", map_source: str = "auto", retrain: bool = False, cores: int = 2,
                      out: Path | None = None, figures: Path | None = None, runs: Path | None = None,
                      seeds=None, algos=None, workdir: Path | None = None, settings: dict | None = None,
                      extra=()) -> list[str]:
    """The ``snakemake`` command line that regenerates ``profile``'s results (see workflow/Snakefile).

    :param settings: more workflow config, e.g. ``{"seeds_td3": "0,1"}`` (see workflow/Snakefile).
    :param workdir: where Snakemake keeps its bookkeeping (``.snakemake/``); every path the workflow writes
        is absolute, so this only separates concurrent pipelines (default: the repository).
    """
    config = [f"profile={profile}", f"map={map_source}", f"retrain={bool(retrain)}"]
    for key, value in (("out", out), ("figures", figures), ("runs", runs)):
        if value is not None:
            config.append(f"{key}={Path(value).resolve()}")
    if seeds is not None:
        config.append("seeds=" + ",".join(str(s) for s in seeds))
    if algos is not None:
        config.append("algos=" + ",".join(algos))
    config += [f"{k}={v}" for k, v in (settings or {}).items()]
    if "--config" in extra or "-C" in extra:
        raise ValueError("pass workflow settings as settings={...} (vinepaper results --set KEY=VALUE): a second "
                         "--config would replace vinepaper's own")
    exe = Path(sys.executable).with_name("snakemake")
    cmd = [str(exe) if exe.exists() else "snakemake", "--snakefile", str(SNAKEFILE),
           "--directory", str(Path(workdir or paths.ROOT).resolve()), "--cores", str(cores),
           "--config", *config, "--rerun-triggers", "mtime", "input", "--printshellcmds", "--show-failed-logs"]
    return cmd + list(extra)


def run_pipeline(*, log=print, capture: bool = False, **kwargs):
    """Run :func:`snakemake_command`; returns its exit status (or the CompletedProcess when ``capture``)."""
    cmd = snakemake_command(**kwargs)
    log("$ " + " ".join(cmd))
    env = dict(os.environ, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"), MPLBACKEND="Agg")
    cwd = Path(kwargs.get("workdir") or paths.ROOT)
    cwd.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=capture, text=True)
    return done if capture else done.returncode


def main(argv=None) -> int:
    """``python -m vinepaper.experiments.pipeline run SRC DST -p name value ...``: what each Snakemake step calls."""
    parser = argparse.ArgumentParser(prog="python -m vinepaper.experiments.pipeline")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="execute one notebook with papermill")
    run.add_argument("src")
    run.add_argument("dst")
    run.add_argument("-p", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"))
    args = parser.parse_args(argv)
    execute(args.src, args.dst, {k: _value(v) for k, v in args.p})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
