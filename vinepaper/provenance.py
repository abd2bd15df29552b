"""What made a result: the commit (and whether the code differed from it), the profile, the map, the policy file
and the versions of the numerical libraries. Stamped on every evaluation, leg table and run summary, and checked
by ``vinepaper verify`` (:mod:`vinepaper.experiments.verify`).

No torch import: versions are read from the installed packages' metadata.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from vinepaper import paths

#: What "dirty" looks at: the code and inputs a result depends on (outputs such as ``figures/`` and ``pretrained/``
#: are what a regeneration writes, so they do not make the tree dirty).
SOURCES = ("vinepaper", "notebooks", "data", "workflow", "pyproject.toml", "environment.lock")
#: The libraries whose versions can move a number.
LIBRARIES = ("numpy", "numba", "torch", "stable_baselines3", "sb3_contrib", "gymnasium")
#: The keys of a stamp, in order.
FIELDS = ("commit", "dirty", "profile", "map", "map_sha256", "policy_sha256", "versions", "inputs")


def sha256_file(path, chunk: int = 1 << 20) -> str:
    """sha256 of a file, read in chunks (bounded memory)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=1)
def git_state(root: str | None = None) -> tuple[str, bool]:
    """``(commit, dirty)`` of the checkout at ``root`` (default: the repository); ``("unknown", True)`` outside a
    git checkout (an installed copy, a tarball). ``dirty``: :data:`SOURCES` differ from the commit.

    ``$VINEPAPER_COMMIT`` (with ``$VINEPAPER_DIRTY`` = 0/1) overrides, for a batch job that runs from a copy.
    """
    if os.environ.get("VINEPAPER_COMMIT"):
        return os.environ["VINEPAPER_COMMIT"], os.environ.get("VINEPAPER_DIRTY", "1") != "0"
    cwd = root or str(paths.ROOT)
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=True,
                                timeout=30).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *SOURCES], cwd=cwd,
                                capture_output=True, text=True, check=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown", True
    return commit, bool(status.strip())


def versions() -> dict[str, str]:
    """Python and :data:`LIBRARIES`' versions (``"absent"`` where one is not installed), and the machine."""
    out = {"python": platform.python_version()}
    for lib in LIBRARIES:
        try:
            out[lib] = version(lib.replace("_", "-"))
        except PackageNotFoundError:
            out[lib] = "absent"
    out["machine"] = platform.machine()
    return out


def cpu() -> dict[str, str | int]:
    """The CPU the numbers were measured on: its model name, its widest instruction set for this project's kernels
    (``"AMX"``, ``"AVX-512 BF16"``, ``"AVX-512"``, ``"AVX2"`` or ``"other"``: what decides whether bfloat16 LSTMs
    run natively, and which float32 kernels oneDNN picks) and its core count. Read from ``/proc/cpuinfo`` (Linux);
    elsewhere ``platform.processor()`` and ``"unknown"``."""
    model, flags = platform.processor() or "unknown", set()
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and model in ("unknown", "", platform.processor()):
            model = value.strip()
        elif key.strip() == "flags" and not flags:
            flags = set(value.split())
    if {"amx_bf16", "amx_tile"} <= flags:
        isa = "AMX"
    elif "avx512_bf16" in flags:
        isa = "AVX-512 BF16"
    elif "avx512f" in flags:
        isa = "AVX-512"
    elif "avx2" in flags:
        isa = "AVX2"
    else:
        isa = "other" if flags else "unknown"
    return {"model": model, "isa": isa, "cores": os.cpu_count() or 1}


def cpu_line() -> str:
    """``CPU: AMD EPYC (AVX2), 2 cores`` for a benchmark's header."""
    c = cpu()
    return f"CPU: {c['model']} ({c['isa']}), {c['cores']} cores"


def stamp(*, profile: str | None, map_name: str, map_sha256: str, policy: str | os.PathLike | None = None,
          inputs: dict[str, str] | None = None) -> dict:
    """The provenance of one result (:data:`FIELDS`): made now, by this checkout, from ``policy`` (a policy file,
    hashed) on the map ``map_name`` (``"aerial"`` or ``"synthetic"``) whose content hashes to ``map_sha256``;
    ``inputs``: the sha256 of every file the step read (:func:`vinepaper.experiments.steps.input_hashes`), by which
    the pipeline tells whether the result is current."""
    commit, dirty = git_state()
    return {"commit": commit, "dirty": dirty, "profile": profile, "map": map_name, "map_sha256": map_sha256,
            "policy_sha256": sha256_file(policy) if policy is not None else None, "versions": versions(),
            "inputs": inputs}


def short(st: dict | None) -> str:
    """One line for a page or a table's footer: ``commit 1a2b3c4 (dirty) · profile quick · map aerial``."""
    if not st:
        return "provenance: not recorded"
    commit = str(st.get("commit", "unknown"))[:7] + (" (dirty)" if st.get("dirty") else "")
    v = st.get("versions") or {}
    libs = ", ".join(f"{k} {v[k]}" for k in ("torch", "numpy", "numba") if k in v)
    return f"commit {commit} · profile {st.get('profile')} · map {st.get('map')} · {libs}"


def repo_path(path) -> str:
    """``path`` relative to the repository where it lies inside it (for messages and manifests)."""
    p = Path(path).resolve()
    try:
        return str(p.relative_to(paths.ROOT))
    except ValueError:
        return str(p)
