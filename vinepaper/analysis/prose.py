"""Numbers in prose come from the results: README.md and docs/ quote the results step's tables between markers,
and this module writes those blocks (``sync``) and finds the stale ones (``stale``; a test fails on any).

A block names the file it quotes, relative to the repository::

    <!-- generated from figures/table1.md: do not edit, `python -m vinepaper.analysis.prose` rewrites it -->
    ... the file's table ...
    <!-- end generated -->

The quoted file's first paragraph (the stamp ``save_table`` writes above a table: profile, seeds, map) becomes a
sentence in italics under the table. Pure text; no torch.
"""

from __future__ import annotations

import re
from pathlib import Path

from vinepaper import paths
from vinepaper.io import write_text

BEGIN = "<!-- generated from {src}: do not edit, `python -m vinepaper.analysis.prose` rewrites it -->"
END = "<!-- end generated -->"
BLOCK = re.compile(r"<!-- generated from (?P<src>[^\s:]+):[^\n]*-->\n(?P<body>.*?)" + re.escape(END), re.S)
#: The documents whose blocks the results step rewrites.
DOCUMENTS = ("README.md", "docs/model.md", "docs/results.md", "docs/training.md", "docs/pipeline.md")


def render(src: Path) -> str:
    """The body a block quoting ``src`` holds: its table, then its stamp paragraph in italics."""
    text = Path(src).read_text().strip()
    head, sep, rest = text.partition("\n\n")
    if sep and not head.lstrip().startswith("|"):
        return f"{rest.strip()}\n\n*{head.strip()}*\n"
    return text + "\n"


def blocks(doc: Path) -> list[tuple[str, str]]:
    """``[(src, body)]`` of every generated block in ``doc``."""
    return [(m["src"], m["body"]) for m in BLOCK.finditer(Path(doc).read_text())]


def stale(doc: Path, root: Path = paths.ROOT) -> list[str]:
    """The sources whose block in ``doc`` no longer says what the file says (or whose file is missing)."""
    out = []
    for src, body in blocks(doc):
        f = root / src
        if not f.exists() or body != render(f):
            out.append(src)
    return out


def sync(doc: Path, root: Path = paths.ROOT) -> list[str]:
    """Rewrite every generated block of ``doc`` from its file (atomically; only when something changed).
    Returns the sources rewritten.

    :raises FileNotFoundError: a block names a file that is not there.
    """
    text = Path(doc).read_text()
    changed = []

    def fill(m):
        f = root / m["src"]
        if not f.exists():
            raise FileNotFoundError(f"{doc}: a generated block quotes {m['src']}, which does not exist")
        body = render(f)
        if body != m["body"]:
            changed.append(m["src"])
        return BEGIN.format(src=m["src"]) + "\n" + body + END

    new = BLOCK.sub(fill, text)
    if new != text:
        write_text(doc, new)
    return changed


def main() -> int:
    for name in DOCUMENTS:
        for src in sync(paths.ROOT / name):
            print(f"{name}: rewrote the block from {src}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
