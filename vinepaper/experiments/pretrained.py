"""Pretrained agents kept in the repository (``pretrained/<profile>/<algo>-seed<seed>/``).

Each holds what a reader needs to evaluate and plot without training: the weights acting needs
(``policy.safetensors``, data only: :func:`vinepaper.agents.save_policy`), the episode log
(``episodes.csv.gz``), the periodic evaluation on the training routes (``eval.csv``), the resolved
configuration, the versions that produced it, the run summary, the test-scenario evaluation
(``evaluation.json`` and its traces) and the scenario benchmark's legs (``benchmark.csv.gz``). No optimiser
states, replay buffers or checkpoints: retraining is a choice (``vinepaper results --retrain``), not a
requirement.
"""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path

from vinepaper import paths
from vinepaper.experiments import runtables
from vinepaper.io import atomic_write, copy

PRETRAINED = paths.PRETRAINED
POLICY = paths.POLICY_FILE
KEEP = (POLICY, "eval.csv", "config.json", "versions.json", "summary.json")
EVALUATION = ("evaluation.json", "trace-*.npz", "segment-*.npz", "benchmark.csv.gz")
#: Published with a run too (and installed only where current: the pipeline says which)
TABLES = runtables.published_files()  # perturbed, crops, validation, fresh (.csv.gz)


def pretrained_dir(profile: str, algo: str, seed: int, root: Path | None = None) -> Path:
    return paths.RunId(profile, algo, seed).pretrained(root or PRETRAINED)


def available(profile: str, algo: str, seed: int, root: Path | None = None) -> bool:
    return (pretrained_dir(profile, algo, seed, root) / POLICY).exists()


def load_pretrained(algo: str, seed: int = 0, profile: str = "quick", *, device: str = "cpu", root: Path | None = None,
                    dtype: str = "float64"):
    """A committed policy, ready to act: ``vinepaper.load_pretrained("sac", seed=0)``.

    Returns the object :func:`vinepaper.agents.load_policy` gives (``predict(obs, state, episode_start,
    deterministic) -> (action, state)``; the recurrent agents carry their LSTM state in ``state``), in float64 by
    default: the same actions on every CPU (``dtype="float32"`` for the weights' own precision).

    :raises FileNotFoundError: no such policy, naming the seeds of ``algo`` that are committed under ``profile``.
    """
    from vinepaper.agents import load_policy
    from vinepaper.agents.registry import check_algo

    check_algo(algo)
    path = pretrained_dir(profile, algo, seed, root) / POLICY
    if not path.exists():
        base = Path(root or PRETRAINED) / profile
        have = [r.seed for r in paths.RunId.runs(base, algo) if (base / r.name / POLICY).exists()]
        there = (f"seeds {have} are there" if have else f"none of {algo} is committed for profile {profile!r} "
                 f"(train one: vinepaper train --algo {algo} --profile {profile})")
        raise FileNotFoundError(f"no committed {algo} policy for seed {seed} under {base}: {there}")
    return load_policy(algo, path, device=device, dtype=dtype)


def install(src: Path, run: Path) -> Path:
    """Make ``run`` a finished run from the pretrained files in ``src`` (the episode log decompressed): its
    weights and training logs, not its results (:func:`install_results` copies those too; the pipeline's
    ``evaluate`` and ``benchmark`` steps make them for a run whose committed results are out of date)."""
    src, run = Path(src), Path(run)
    if not (src / POLICY).exists():
        raise FileNotFoundError(f"no pretrained policy in {src}: train it (vinepaper results --retrain, or "
                                f"vinepaper train ...)")
    run.mkdir(parents=True, exist_ok=True)
    for name in KEEP[1:]:
        if (src / name).exists():
            copy(src / name, run / name)
    if (src / "episodes.csv.gz").exists():
        def gunzip(tmp):
            with gzip.open(src / "episodes.csv.gz", "rb") as fin, open(tmp, "wb") as fout:
                shutil.copyfileobj(fin, fout)

        atomic_write(run / "episodes.csv", gunzip)
    copy(src / POLICY, run / POLICY)  # its presence marks the run complete
    return run


def install_results(src: Path, run: Path, *, tables=()) -> Path:
    """:func:`install`, and the committed test evaluation (``evaluation.json`` with its traces) and leg table with
    it: what the pipeline does for a run whose committed results are current
    (:func:`vinepaper.experiments.currency.committed_result_state`), so nothing is computed again. The evaluation
    is copied last: its presence says the traces are there. ``tables``: the other result tables to copy too (of
    :data:`TABLES`: those the pipeline found current)."""
    src, run = Path(src), Path(run)
    install(src, run)
    for name in tables:
        copy(src / name, run / name)
    for pattern in EVALUATION:
        for f in sorted(src.glob(pattern)):
            if f.name != "evaluation.json":
                copy(f, run / f.name)
    copy(src / "evaluation.json", run / "evaluation.json")
    return run


def same_policy(run: Path, dst: Path) -> bool:
    """Whether ``dst`` already holds ``run``'s policy (the same sha256): a published run, whose committed results
    (re-derived or re-stamped since, say) a second publish would overwrite with the run's own."""
    from vinepaper.provenance import sha256_file

    a, b = Path(run) / POLICY, Path(dst) / POLICY
    return a.exists() and b.exists() and sha256_file(a) == sha256_file(b)


def publish(run: Path, dst: Path) -> Path:
    """Copy a finished run's shareable files (see the module docstring) into ``dst``.

    Publishing reads data only: a run that holds an older vinepaper's ``policy.zip`` and no ``policy.safetensors``
    is refused (reading a zip unpickles it, which can run any code it holds). Convert that one file first, by
    name, if you trust it: ``vinepaper convert-policy <run>/policy.zip --algo <algo> --trusted``.

    :raises FileNotFoundError: ``run`` has no ``policy.safetensors``; nothing is written.
    """
    run, dst = Path(run), Path(dst)
    if not (run / POLICY).exists():
        if (run / "policy.zip").exists():
            algo = paths.RunId.of(run).algo
            raise FileNotFoundError(
                f"{run} holds a policy.zip and no {POLICY}: publish reads no zip (unpickling runs code); if you "
                f"trust it, convert it first: vinepaper convert-policy {run / 'policy.zip'} --algo {algo} --trusted")
        raise FileNotFoundError(f"{run} has no {POLICY} (vinepaper.experiments.training.export_policy writes it)")
    dst.mkdir(parents=True, exist_ok=True)
    for name in KEEP:
        if (run / name).exists():
            copy(run / name, dst / name)
    if (run / "episodes.csv").exists():
        def gz(tmp):  # no time and a fixed name in the gzip header: the same log gives the same bytes
            with (open(run / "episodes.csv", "rb") as fin, open(tmp, "wb") as raw,
                  gzip.GzipFile(".episodes.csv.gz.partial", "wb", fileobj=raw, mtime=0) as fout):
                shutil.copyfileobj(fin, fout)

        atomic_write(dst / "episodes.csv.gz", gz)
    for pattern in (*EVALUATION, *TABLES):
        for f in run.glob(pattern):
            copy(f, dst / f.name)
    return dst
