"""Writing files so that a reader never sees half of one: the one place vinepaper writes atomically.

Every writer goes through :func:`atomic_write`: the content goes to a temporary file beside the target (same
directory, so the rename cannot cross file systems), named ``.<name>.<random>.partial<suffix>`` (the real suffix
kept last, for writers that look at it, e.g. SB3's ``save`` or matplotlib's ``savefig``), and is renamed onto
the target only when it is complete. If writing fails or is interrupted, the temporary file is removed and the
target is left as it was.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

PARTIAL = ".partial"  # every temporary name contains it (and starts with a dot): easy to find and to ignore


def atomic_write(path: str | os.PathLike, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it onto ``path``.

    :param write: writes the complete content to the path it is given (it may replace the empty file there).
    :return: ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=PARTIAL + path.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600; a result file follows the umask like any other
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def is_partial(path: str | os.PathLike) -> bool:
    """Whether ``path`` is one of :func:`atomic_write`'s temporary files (``.<name>.<random>.partial<suffix>``): a
    write in progress, or one a killed process left behind; never a result to read."""
    name = Path(path).name
    return name.startswith(".") and PARTIAL in name


def _umask() -> int:
    """The process's umask, read without changing it (Linux ``/proc``), else by setting and restoring it."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text(path: str | os.PathLike, text: str) -> Path:
    """``text`` into ``path`` (UTF-8), atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """``data`` into ``path``, atomically."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def write_json(path: str | os.PathLike, obj: Any, *, indent: int = 2, default: Callable | None = str) -> Path:
    """``obj`` as JSON into ``path``, atomically.

    :param default: how values JSON cannot hold are written (``str`` by default; :func:`jsonable` for numpy).
    """
    return write_text(path, json.dumps(obj, indent=indent, default=default))


def copy(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Copy ``src`` to ``dst`` atomically, keeping its modification time (the pipeline compares times, so a
    re-copied but unchanged file must not look new)."""
    return atomic_write(dst, lambda tmp: shutil.copy2(src, tmp))


def jsonable(x: Any) -> Any:
    """A ``default=`` for :func:`json.dumps` that stores numpy scalars and arrays and refuses anything else."""
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"cannot store {type(x).__name__} in a results file")
