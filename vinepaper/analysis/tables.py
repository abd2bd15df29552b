"""Writing result tables: CSV for machines, Markdown for people, both atomically, with a provenance note."""

from __future__ import annotations

import re
from pathlib import Path

from vinepaper.io import write_text


def to_markdown(df, *, floatfmt: str = ".2f") -> str:
    """A GitHub-style Markdown table of a DataFrame (index dropped)."""
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        cells = []
        for v in row:
            if isinstance(v, float):
                cells.append("" if v != v else format(v, floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: The provenance a table's note ends with (:func:`made_by`); a regeneration that reproduces everything else keeps
#: the file as it was, and so its record of the commit that first made these numbers.
MADE_BY = re.compile(r"(?: · )?made by commit (?:[0-9a-f]{7,40}|unknown)(?: \(dirty\))?")


def made_by() -> str:
    """`` · made by commit 1a2b3c4`` (`` (dirty)`` when the code differed from it): what a table's note ends with."""
    from vinepaper.provenance import git_state

    commit, dirty = git_state()
    return f" · made by commit {commit[:7]}" + (" (dirty)" if dirty else "")


def save_table(df, name: str, figures_dir, *, note: str = "") -> tuple[Path, Path]:
    """Write ``df`` as ``figures_dir/name.csv`` and ``name.md`` (with ``note`` above the table, ending with the
    commit that made it, :func:`made_by`). A Markdown file that already says the same but for that commit is left
    as it is: regenerating unchanged results changes no file."""
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    csv, md = figures_dir / f"{name}.csv", figures_dir / f"{name}.md"
    text = df.to_csv(index=False)
    if not csv.exists() or csv.read_text(encoding="utf-8") != text:
        write_text(csv, text)
    body = (f"{note}{made_by()}" if note else made_by().removeprefix(" · ")) + "\n\n" + to_markdown(df)
    old = md.read_text(encoding="utf-8") if md.exists() else None
    if old is None or MADE_BY.sub("", old, count=1) != MADE_BY.sub("", body, count=1):
        write_text(md, body)
    return csv, md


#: Where measurements go (wall times, milliseconds per query): ``figures/timings/``, apart from the results, stamped
#: with the machine; a regeneration leaves them alone unless asked to measure (``measure_timings``).
TIMINGS = "timings"


def save_timings(df, name: str, figures_dir, *, note: str = "") -> tuple[Path, Path]:
    """Write a table of measurements as ``figures_dir/timings/name.csv`` and ``.md``, the CPU it was measured on
    (:func:`vinepaper.provenance.cpu_line`) in the note. Timings cannot repeat, so they never sit in a results
    table: a regeneration that reproduces every result leaves ``figures/`` as it was."""
    from vinepaper.provenance import cpu_line

    return save_table(df, name, Path(figures_dir) / TIMINGS, note="; ".join(x for x in (note, cpu_line()) if x))


def load_timings(name: str, *figures_dirs):
    """``(table, note)`` of the first of ``figures_dirs`` where :func:`save_timings` wrote ``name`` (a notebook
    passes its own folder, then the committed ``figures/``); ``(None, "")`` when none has it."""
    import pandas as pd

    for d in figures_dirs:
        csv, md = Path(d) / TIMINGS / f"{name}.csv", Path(d) / TIMINGS / f"{name}.md"
        if csv.exists():
            return pd.read_csv(csv), md.read_text().split("\n\n", 1)[0] if md.exists() else ""
    return None, ""
