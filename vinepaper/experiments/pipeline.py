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
import threading
import time
from pathlib import Path

from vinepaper import paths
from vinepaper.io import atomic_write

NOTEBOOKS = ("01_robot_model", "02_mdp", "03_baselines", "04_train", "05_evaluate", "06_results",
             "07_generalisation", "08_beyond")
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
    failed = dst.with_name(dst.name + FAILED)
    failed.unlink(missing_ok=True)

    def run(tmp):
        try:
            pm.execute_notebook(str(src), str(tmp), parameters=parameters or {}, cwd=str(src.parent),
                                progress_bar=False, kernel_name="python3", kernel_manager_class=_ipc_kernels())
        except pm.PapermillExecutionError as exc:
            # keep what ran, under a name no step takes for a finished notebook, and say where it stopped
            if Path(tmp).exists():
                os.replace(tmp, failed)
            raise StepFailed(f"{src.name} failed at In [{exc.exec_count}] ({exc.ename}: {exc.evalue}); the "
                             f"partly executed notebook is {failed}") from exc
        _sign(tmp)

    atomic_write(dst, run)
    log(f"    done in {time.perf_counter() - t0:.1f} s -> {dst}")
    return dst


def _sign(path) -> None:
    """Sign an executed notebook (Jupyter's notary, this user's key), so JupyterLab on this machine opens it
    trusted: its outputs were made here by the pipeline, not received."""
    import nbformat
    from nbformat.sign import NotebookNotary

    nb = nbformat.read(str(path), as_version=4)
    NotebookNotary().sign(nb)


def _ipc_kernels():
    """A kernel manager that talks to its kernel over local sockets (IPC), not TCP: nothing listens on a network
    port, and the kernel has no reason to warn that its TCP traffic is unencrypted."""
    import uuid

    from jupyter_client.manager import AsyncKernelManager
    from jupyter_core.paths import jupyter_runtime_dir

    class IPCKernelManager(AsyncKernelManager):
        def __init__(self, **kw):
            super().__init__(**kw)
            self.transport = "ipc"
            # one socket path per kernel (the default, "kernel-ipc" in the working directory, is shared by every
            # kernel started there: two steps at once would read each other's messages)
            Path(jupyter_runtime_dir()).mkdir(parents=True, exist_ok=True)
            self.ip = str(Path(jupyter_runtime_dir()) / f"vinepaper-{uuid.uuid4().hex}")

    return IPCKernelManager


#: What a failed step's partly executed notebook is called: ``<name>.ipynb.failed`` beside where the finished one
#: would be (never read as a finished notebook).
FAILED = ".failed"


class StepFailed(RuntimeError):
    """A notebook step stopped at an error: names the cell and the partly executed notebook kept beside."""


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


#: workflow settings ``settings=`` (``vinepaper results --set KEY=VALUE``) may give; the rest have flags
SETTINGS = ("train_threads", "code", "pretrained", "measure_timings")


def _check_request(profile, map_source, cores, out, figures, runs, seeds, algos, settings) -> None:
    """Every value of a pipeline request checked before Snakemake starts: one clear ``ValueError``."""
    from vinepaper.agents.registry import check_algo
    from vinepaper.profiles import load_profile
    from vinepaper.sim.aerial import MAP_CHOICES

    prof = load_profile(profile)
    if map_source not in MAP_CHOICES:
        raise ValueError(f"map {map_source!r} is not one of {', '.join(MAP_CHOICES)}")
    if isinstance(cores, bool) or not isinstance(cores, int) or cores < 1:
        raise ValueError(f"cores must be a whole number >= 1, got {cores!r}")
    for name, value in (("out", out), ("figures", figures), ("runs", runs)):
        if value is not None and Path(value).exists() and not Path(value).is_dir():
            raise ValueError(f"{name} directory {str(value)!r} is a file")
    for a in algos or ():
        check_algo(a)
    if algos is not None and not algos:
        raise ValueError("algos is empty: name at least one algorithm (e.g. ppo)")
    budgets = set(prof.algos)
    missing = [a for a in (algos or prof.pipeline_algos) if a not in budgets]
    if missing:
        raise ValueError(f"profile {profile!r} has no budget for {', '.join(missing)} (it trains "
                         f"{', '.join(sorted(budgets))})")

    def seed_list(value, what):
        try:
            out = [int(x) for x in (value.split(",") if isinstance(value, str) else value)]
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be comma-separated seed numbers, got {value!r}") from None
        known = sorted(set(prof.seeds).union(*(prof.seeds_for(a) for a in prof.algos)))
        bad = [x for x in out if x not in known]
        if bad:
            raise ValueError(f"{what}: seed(s) {bad} are not among profile {profile!r}'s seeds {known}")
        return out

    if seeds is not None:
        seed_list(seeds, "seeds")
    for key, value in settings.items():
        if key.startswith("seeds_"):
            check_algo(key[len("seeds_"):])
            seed_list(value, key)
        elif key == "train_threads":
            if not str(value).isdigit() or int(value) < 1:
                raise ValueError(f"train_threads must be a whole number >= 1, got {value!r}")
        elif key not in SETTINGS:
            flags = {"profile": "--profile", "map": "--map", "retrain": "--retrain", "seeds": "--seeds",
                     "algos": "--algos", "out": "--build-dir", "figures": "--figures-dir", "runs": "--runs-dir"}
            hint = f" (use {flags[key]})" if key in flags else ""
            raise ValueError(f"unknown workflow setting {key!r}{hint}: --set takes "
                             f"{', '.join(SETTINGS)} or seeds_<algo>")


def snakemake_command(*, profile: str = "quick", map_source: str = "auto", retrain: bool = False, cores: int = 2,
                      out: Path | None = None, figures: Path | None = None, runs: Path | None = None,
                      seeds=None, algos=None, workdir: Path | None = None, settings: dict | None = None,
                      extra=()) -> list[str]:
    """The ``snakemake`` command line that regenerates ``profile``'s results (see workflow/Snakefile).

    :param settings: more workflow config, e.g. ``{"seeds_td3": "0,1"}`` (see workflow/Snakefile).
    :param workdir: where Snakemake keeps its bookkeeping (``.snakemake/``); every path the workflow writes
        is absolute, so this only separates concurrent pipelines (default: the repository).
    """
    _check_request(profile, map_source, cores, out, figures, runs, seeds, algos, settings or {})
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
           "--config", *config, "--rerun-triggers", "mtime", "params", "input", "--printshellcmds",
           "--show-failed-logs", "--rerun-incomplete"]  # a step an interruption cut short is simply run again
    return cmd + list(extra)


#: matplotlib backend of the notebooks' kernels (ipykernel's own inline backend).
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"
PIDFILE = "vinepaper-pipeline.pid"  # in <workdir>/.snakemake/: the Snakemake process of the running pipeline


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (exited, not yet reaped) is not alive
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[-1][:1] != "Z"
    except OSError:
        return True


def _clear_stale_lock(cmd: list[str], cwd: Path, env: dict, log) -> None:
    """If a pipeline in this directory was killed, its Snakemake lock is left behind: remove it when the process
    that held it is gone; refuse when it is still running."""
    meta = cwd / ".snakemake"
    locks = meta / "locks"
    pidfile = meta / PIDFILE
    pid = int(pidfile.read_text().strip() or 0) if pidfile.exists() else 0
    if pid and _alive(pid):
        raise RuntimeError(f"another vinepaper pipeline (Snakemake pid {pid}) is running in {cwd}: wait for it, or "
                           f"stop it (kill -INT {pid}) and run the same command again")
    if locks.exists() and any(locks.iterdir()):
        log(f"removing the lock a stopped pipeline left in {locks}")
        subprocess.run([c for c in cmd if c not in ("--printshellcmds", "--show-failed-logs", "--rerun-incomplete")]
                       + ["--unlock"], cwd=cwd, env=env, capture_output=True, text=True, check=False)
    pidfile.unlink(missing_ok=True)


def run_pipeline(*, log=print, capture: bool = False, **kwargs):
    """Run :func:`snakemake_command`; returns its exit status (or the CompletedProcess when ``capture``).

    Snakemake runs in a session of its own: Ctrl-C here (or SIGTERM, or SIGHUP) is forwarded to it (and its jobs)
    once, as SIGINT, and this waits while it stops them and cleans up (a second signal sends SIGTERM, a third
    SIGKILL, however soon it follows the first). A rerun of
    the same command then continues: a lock whose owner is gone is removed, and steps cut short rerun
    (``--rerun-incomplete``). Returns 130 after an interruption.
    """
    import signal

    cmd = snakemake_command(**kwargs)
    log("$ " + " ".join(cmd))
    # the notebooks' kernels draw inline, so the executed copies keep their figures (Agg would leave them empty)
    env = dict(os.environ, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"), MPLBACKEND=INLINE_BACKEND)
    cwd = Path(kwargs.get("workdir") or paths.ROOT)
    cwd.mkdir(parents=True, exist_ok=True)
    _clear_stale_lock(cmd, cwd, env, log)
    pipe = subprocess.PIPE if capture else None
    interrupts, out, err = 0, "", ""
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
    proc, early = None, []
    forwarded = (signal.SIGTERM, signal.SIGHUP)
    main = threading.current_thread() is threading.main_thread()
    # a process started in the background by a shell without job control (`vinepaper results &` in a script)
    # inherits SIGINT ignored, and so would Snakemake and its jobs, deaf to the SIGINT that stops them: while
    # Snakemake starts, SIGINT is handled here (exec resets a handled signal to the default, never an ignored
    # one), then ignored again, so this process still ignores the terminal's Ctrl-C as its shell asked
    deaf = main and signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    handled = (*forwarded, signal.SIGINT)

    def stop():
        # one signal at a time: the others wait (blocked) until this one is forwarded and said, so a second Ctrl-C
        # that comes while the first is being forwarded escalates in order and never interrupts the message
        nonlocal interrupts
        if main:
            signal.pthread_sigmask(signal.SIG_BLOCK, handled)
        try:
            sig = sigs[min(interrupts, len(sigs) - 1)]
            interrupts += 1
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            log(f"\nstopping the pipeline ({sig.name} to Snakemake and its jobs; finished steps are kept)")
        finally:
            if main:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, handled)

    def _on_signal(signum, frame):
        # SIGINT (Ctrl-C), SIGTERM (a scheduler, `timeout`) and SIGHUP (a closed terminal) are counted and
        # forwarded, never raised; one that comes while Snakemake starts is kept and forwarded once it runs
        if proc is None:
            early.append(signum)
        else:
            stop()

    previous = {}
    # the handlers go in before Snakemake starts: a signal that arrives while it starts is forwarded too, never
    # the default that would end this process and leave Snakemake and its jobs running
    if main:
        previous = {s: signal.signal(s, _on_signal) for s in (*forwarded, *(() if deaf else (signal.SIGINT,)))}
    pidfile = cwd / ".snakemake" / PIDFILE
    try:
        if deaf:
            signal.signal(signal.SIGINT, _on_signal)
        try:
            proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=pipe, stderr=pipe, text=True,
                                    start_new_session=True)
        finally:
            if deaf:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
        for _ in early:
            stop()
        pidfile.parent.mkdir(parents=True, exist_ok=True)
        pidfile.write_text(str(proc.pid))
        out, err = proc.communicate()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    pidfile.unlink(missing_ok=True)
    # a signal after Snakemake had finished (before the handlers were restored) stopped nothing
    rc = 130 if interrupts and proc.returncode != 0 else proc.returncode
    if capture:
        return subprocess.CompletedProcess(cmd, rc, out, err)
    return rc


def install_current(pretrained: Path, runs: Path, names: list[str], *, tables=None, log=print) -> list[Path]:
    """The pipeline's ``install`` step: copy the committed runs ``names`` (``sac-seed0`` ...) of ``pretrained``
    (``pretrained/<profile>/``) into ``runs`` with their evaluations and leg tables, whose recorded inputs the
    Snakefile found current: nothing is trained, evaluated or driven. ``tables``: ``{file: runs}``, the other result
    tables (perturbed rollouts, alternative crops) current too and copied with them; for the others those steps
    run."""
    from vinepaper.experiments.pretrained import install_results

    tables = tables or {}
    out = [install_results(Path(pretrained) / n, Path(runs) / n, tables=[f for f, ns in tables.items() if n in ns])
           for n in names]
    log(f"installed {len(out)} committed run(s) whose evaluations and leg tables are current "
        f"(their recorded inputs match): {', '.join(names)}")
    return out


def main(argv=None) -> int:
    """``python -m vinepaper.experiments.pipeline run SRC DST -p name value ...``: what each Snakemake step calls
    (and ``install PRETRAINED RUNS NAME...``: the install step)."""
    parser = argparse.ArgumentParser(prog="python -m vinepaper.experiments.pipeline")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="execute one notebook with papermill")
    run.add_argument("src")
    run.add_argument("dst")
    run.add_argument("-p", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"))
    inst = sub.add_parser("install", help="install committed runs whose results are current")
    inst.add_argument("pretrained")
    inst.add_argument("runs")
    inst.add_argument("names", nargs="+")
    inst.add_argument("--table", action="append", default=[], metavar="FILE=RUN,RUN",
                      help="a result table current too for these runs (repeatable)")
    args = parser.parse_args(argv)
    if args.command == "install":
        tables = {f: set(ns.split(",")) for f, _, ns in (t.partition("=") for t in args.table)}
        install_current(Path(args.pretrained), Path(args.runs), args.names, tables=tables)
        return 0
    try:
        execute(args.src, args.dst, {k: _value(v) for k, v in args.p})
    except StepFailed as exc:
        print(f"vinepaper: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
