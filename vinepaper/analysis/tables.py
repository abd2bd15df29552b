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
