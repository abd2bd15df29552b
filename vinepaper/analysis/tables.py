"""Writing result tables: CSV for machines, Markdown for people, both atomically, with a provenance note."""

from __future__ import annotations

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


def save_table(df, name: str, figures_dir, *, note: str = "") -> tuple[Path, Path]:
    """Write ``df`` as ``figures_dir/name.csv`` and ``name.md`` (with ``note`` above the table)."""
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    csv, md = figures_dir / f"{name}.csv", figures_dir / f"{name}.md"
    write_text(csv, df.to_csv(index=False))
    write_text(md, (f"{note}\n\n" if note else "") + to_markdown(df))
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
