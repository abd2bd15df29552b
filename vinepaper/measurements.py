"""Measurements as committed records: ``python benchmarks/bench_<x>.py --write figures/timings`` writes
``<name>.csv`` (the figures, one row each) and ``<name>.md`` (a stamp line, then a markdown table), which the
documents quote in generated blocks (:mod:`vinepaper.analysis.prose`), so no measured number is typed into prose.

A measurement is not a result: it depends on the machine and on what else runs on it, so the pipeline never takes
it again by itself, and its stamp names what it was measured with: the script, the CPU, the threads, the load
average while timing and the commit. Pure Python; no torch.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from vinepaper.io import write_text

#: A column of a measurement table: (the row's key, the header, how its value is written).
Column = tuple[str, str, Callable[[object], str]]


def load_average() -> float:
    """The 1-minute load average (nan where the system has none): how busy the machine was while timing."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def stamp(script: str, threads: int | None, load: float | None = None) -> str:
    """``Measured by benchmarks/bench_env.py on AMD EPYC (AVX2), 2 cores, 1 thread(s), load average 2.1 while
    timing · commit 1a2b3c4``: the line above a measurement's table (``threads`` None: not set by the script)."""
    from vinepaper.provenance import cpu, git_state

    c = cpu()
    commit, dirty = git_state()
    load = load_average() if load is None else load
    how = f", {threads} thread(s)" if threads is not None else ""
    return (f"Measured by {script} on {c['model']} ({c['isa']}), {c['cores']} cores{how}, load average {load:.1f} "
            f"while timing · commit {commit[:7]}{' (dirty)' if dirty else ''}")


def table(rows: Sequence[dict], columns: Sequence[Column]) -> str:
    """``rows`` as a markdown table of ``columns``; a key a row lacks is an empty cell."""
    lines = ["| " + " | ".join(h for _, h, _ in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r[k]) if k in r else "" for k, _, fmt in columns) + " |")
    return "\n".join(lines)


def write(out_dir, name: str, rows: Sequence[dict], columns: Sequence[Column], stamp_line: str,
          note: str = "") -> Path:
    """``<out_dir>/<name>.csv`` (every key of ``rows``) and ``<name>.md`` (``stamp_line``, the table of
    ``columns``, then ``note`` if any), each written atomically. Returns the ``.md`` path.

    :raises ValueError: no rows (a record of nothing would quote as an empty table)."""
    if not rows:
        raise ValueError(f"no measurements to write for {name!r}: run the benchmark with at least one figure")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_text(out / f"{name}.csv", buf.getvalue())
    md = out / f"{name}.md"
    write_text(md, stamp_line + "\n\n" + table(rows, columns) + "\n" + (f"\n{note.strip()}\n" if note else ""))
    return md


def fixed(digits: int) -> Callable[[object], str]:
    """A column format: the number with ``digits`` decimals and thousands separators."""
    return lambda v: f"{float(v):,.{digits}f}"


def times(v) -> str:
    """A column format for a speed-up: ``59x`` (``1.18x`` below 10)."""
    v = float(v)
    return f"{v:,.0f}x" if v >= 10 else f"{v:.2f}x"


def text(v) -> str:
    return str(v)
