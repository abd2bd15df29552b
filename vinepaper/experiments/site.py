"""The static site of one profile's results: every executed notebook as a page with its figures, Table 1, the
findings and the figures, each page stamped with the profile, map and seeds behind it.

``vinepaper results`` builds it into ``build/<profile>/site/`` (the pipeline's ``site`` step); open
``index.html`` in any browser, offline. By hand::

    vinepaper site --profile quick --map aerial --seeds '{"ppo": [0, 1, 2]}'

Why nbconvert's HTML exporter, not Jupyter Book: the pages are the pipeline's executed notebooks, already run,
and nbconvert turns each into one self-contained page exactly as JupyterLab shows it (figures embedded), with no
build system, configuration or theme of its own; it is already in the lock (JupyterLab and papermill use it).
Jupyter Book would add a Sphinx build and a theme for pages that hold nothing but executed notebooks.

The pages work offline: the template drops the scripts nbconvert's ``lab`` template fetches from CDNs
(RequireJS, MathJax, Mermaid, the widget manager), and the notebooks' TeX is rendered to MathML, which browsers
draw natively (``latex2mathml``).
"""

from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

from vinepaper import paths
from vinepaper.io import atomic_write, is_partial
from vinepaper.paths import RunId

TEMPLATE_DIR = Path(__file__).resolve().parent / "site_template"
FIGURE_SUFFIXES = (".png", ".gif", ".svg", ".jpg")
_DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.S)
_INLINE = re.compile(r"(?<![\\$\w])\$(?!\s)([^$\n]+?)(?<!\s)\$(?![\w$])")
_CODE = re.compile(r"(```.*?```|`[^`\n]*`)", re.S)


def tex_to_mathml(markdown: str) -> str:
    """``markdown`` with its ``$...$`` and ``$$...$$`` math turned into MathML (code spans left alone; TeX that
    latex2mathml cannot read stays as written)."""
    from latex2mathml.converter import convert

    def conv(m, display):
        try:
            return convert(m.group(1).strip(), display="block" if display else "inline")
        except Exception:  # noqa: BLE001 - an unreadable formula is shown as its source, not an error
            return m.group(0)

    parts = _CODE.split(markdown)
    for i in range(0, len(parts), 2):  # even parts are outside code
        parts[i] = _INLINE.sub(lambda m: conv(m, False), _DISPLAY.sub(lambda m: conv(m, True), parts[i]))
    return "".join(parts)


_ABSOLUTE = re.compile(r"(?<![\w.:/])/(?:[\w.+-]+/)+([\w.+-]*)")


def strip_paths(text: str) -> str:
    """``text`` without the absolute paths of the machine that built it: the repository's become relative
    (``figures/x.png``), any other keeps its last part (``…/x.png``)."""
    from vinepaper import paths

    root = str(paths.ROOT) + "/"
    text = text.replace(root, "")
    return _ABSOLUTE.sub(lambda m: "…/" + m.group(1), text)


def stamp_text(profile: str, map_source: str, seeds: dict, version: str | None = None) -> str:
    """The one line every page carries: ``vinepaper 0.1.0 · profile quick · map aerial · seeds SAC 0-4, ... ·
    commit 1a2b3c4`` (the commit that built it, ``(dirty)`` when the code differed from it)."""
    from vinepaper import __version__
    from vinepaper.provenance import git_state

    def span(v):
        v = sorted(int(x) for x in v)
        return f"{v[0]}-{v[-1]}" if v and v == list(range(v[0], v[-1] + 1)) and len(v) > 2 else ", ".join(map(str, v))

    per = "; ".join(f"{a} {span(s)}" for a, s in seeds.items()) or "none"
    commit, dirty = git_state()
    return (f"vinepaper {version or __version__} · profile {profile} · map {map_source} · seeds {per} · commit "
            f"{commit[:7]}" + (" (dirty)" if dirty else ""))


def seeds_of(notebooks_dir) -> dict[str, list[int]]:
    """``{algo: [seeds]}`` from the pipeline's executed training notebooks (``04_train-<algo>-seed<N>.ipynb``), for
    the stamp of a site built by hand."""
    out: dict[str, list[int]] = {}
    for p in sorted(Path(notebooks_dir).glob(f"04_train-{RunId.glob()}.ipynb")):
        try:
            rid = RunId.parse("", p.stem.removeprefix("04_train-"))
        except ValueError:  # not a training notebook's name
            continue
        out.setdefault(rid.algo, []).append(rid.seed)
    from vinepaper.analysis.runs import known_algos

    order = {a: i for i, a in enumerate(known_algos())}
    return {a: sorted(out[a]) for a in sorted(out, key=lambda a: (order.get(a, len(order)), a))}


def notebook_page(nb_path: Path, stamp: str) -> str:
    """One executed notebook as a self-contained HTML page (figures embedded, no external scripts)."""
    import nbformat
    from nbconvert import HTMLExporter

    nb = nbformat.read(nb_path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = tex_to_mathml(cell.source)
        elif cell.cell_type == "code":
            cell.source = strip_paths(cell.source)
            for out in cell.get("outputs", []):
                data = out.get("data", {})
                if "text/markdown" in data:  # a Markdown() output: its TeX drawn like the markdown cells'
                    data["text/markdown"] = tex_to_mathml(data["text/markdown"])
                    data.pop("text/plain", None)
                for key in ("text/plain", "text/html", "text/markdown"):
                    if key in data:
                        data[key] = strip_paths(data[key] if isinstance(data[key], str) else "".join(data[key]))
                if "text" in out:
                    out["text"] = strip_paths(out["text"] if isinstance(out["text"], str) else "".join(out["text"]))
    nb.metadata.pop("widgets", None)  # widget views need the widget manager's script from a CDN
    exporter = HTMLExporter(template_name="vinepaper-site", extra_template_basedirs=[str(TEMPLATE_DIR)])
    body, _ = exporter.from_notebook_node(nb, resources={"vinepaper_stamp": stamp, "metadata": {"name": nb_path.stem}})
    return body


def _page(title: str, stamp: str, body: str) -> str:
    head = ('<meta charset="utf-8">\n<link rel="icon" href="data:,">\n'
            f"<title>{html.escape(title)}</title>\n" '<link rel="stylesheet" href="site.css">')
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n{head}\n</head>\n<body>\n'
            f'<div class="vp-stamp">{html.escape(stamp)}</div>\n<main>\n{body}\n</main>\n</body>\n</html>\n')


def _markdown(text: str) -> str:
    import mistune

    return mistune.create_markdown(plugins=["table"])(text)


def runs_page(runs_dir, figures_dir, notebooks_dir, profile: str | None = None) -> tuple[str, int]:
    """``(body, n)``: one section per run of ``runs_dir`` (``<algo>-seed<N>/``): its budget, its learning curve
    (``04_train_<profile>_<algo>_seed<N>.png`` from ``figures_dir``), its test-scenario outcome and what made the
    evaluation (:func:`vinepaper.provenance.short`), with links to the run's executed notebooks where the
    pipeline executed them (a run installed from ``pretrained/`` with current results has none: nothing ran).
    ``profile``: the runs' profile (default: ``runs_dir``'s name), whose learning curves are shown."""
    from vinepaper import provenance

    runs_dir, figures_dir, notebooks_dir = Path(runs_dir), Path(figures_dir), Path(notebooks_dir)
    parts, n = [], 0
    for rid in RunId.runs(runs_dir):
        run = runs_dir / rid.name
        if profile is not None:
            rid = RunId(profile, rid.algo, rid.seed)
        algo, seed = rid.algo, str(rid.seed)
        n += 1
        cfg, ev, summary = ({} for _ in range(3))
        for name, box in (("config.json", cfg), ("evaluation.json", ev), ("summary.json", summary)):
            try:
                box.update(json.loads((run / name).read_text()))
            except (OSError, ValueError):
                pass
        parts.append(f'<h2 id="{html.escape(run.name)}">{html.escape(algo)}, seed {seed}</h2>')
        facts = [f"{k}: {cfg[k]:,}" if isinstance(cfg.get(k), int) else f"{k}: {cfg[k]}"
                 for k in ("task", "total_timesteps", "total_episodes") if cfg.get(k) is not None]
        facts += [f"best success on the training routes: {summary['best_success']}"] if "best_success" in summary \
            else []
        parts.append(f"<p>{html.escape(' · '.join(facts))}</p>" if facts else "")
        fig = figures_dir / f"{rid.figure_stem}.png"
        if fig.exists():
            parts.append(f'<figure><img src="../figures/{html.escape(fig.name)}" alt="learning curve" '
                         f'loading="lazy"><figcaption>{html.escape(fig.name)}</figcaption></figure>')
        rows = ev.get("rows") or []
        if rows:
            parts.append("<ul>" + "".join(
                f"<li>scenario {html.escape(str(r.get('scenario')))}: {html.escape(str(r.get('end_reason')))}, "
                f"{r.get('waypoints_reached', '?')} waypoints, {float(r.get('path_length_m', float('nan'))):.2f} m"
                "</li>" for r in rows) + "</ul>")
        parts.append(f"<p class=\"vp-provenance\">evaluation: {html.escape(provenance.short(ev.get('provenance')))}"
                     "</p>")
        links = [f'<a href="{html.escape(p.stem)}.html">{html.escape(p.stem)}</a>'
                 for p in sorted(notebooks_dir.glob(f"0[45]_*-{run.name}.ipynb"))]
        parts.append(f"<p>executed: {' · '.join(links)}</p>" if links else
                     "<p>installed from the committed run with current results: no notebook ran for it</p>")
    return "\n".join(parts), n


_MD_LINK = re.compile(r'href="(?!https?:|#)([^"#]+?)\.md(#[^"]*)?"')


def doc_page(md: Path, stamp: str) -> str:
    """A documentation page (``docs/<name>.md``) as a site page: its Markdown, TeX as MathML, and every link to
    another page of the documentation (``x.md#anchor``) pointing at that page's HTML; ``../README.md`` is the
    site's index."""
    body = _markdown(tex_to_mathml(Path(md).read_text()))
    body = body.replace('href="../README.md"', 'href="../index.html"')
    body = _MD_LINK.sub(lambda m: f'href="{m.group(1)}.html{m.group(2) or ""}"', body)
    title = next((line[2:].strip() for line in Path(md).read_text().splitlines() if line.startswith("# ")), md.stem)
    return _page(f"vinepaper — {title}", stamp, body)


#: The tables the front page shows whole, in this order, each under its heading: Table 1 and its completion, the
#: findings, the benchmark, and the statistics (IQM and probability of improvement) as numbers, not only as images.
SECTIONS = (("table1.md", "Table 1"), ("table1_completion.md", "Routes finished"),
            ("findings.md", "The paper's findings, checked"),
            ("stats_iqm.md", "Interquartile means over seeds, with 95 % stratified-bootstrap intervals"),
            ("stats_probability_of_improvement.md", "Probability of improvement, with 95 % intervals"),
            ("benchmark_legs_finished_summary.md", "The scenario benchmark: legs finished"),
            ("findings_generalisation.md", "Beyond the paper's two crops, checked"),
            ("findings_beyond.md", "Every controller against weighted A* + the tracker"))


def figure_block(fig: Path, sections: frozenset = frozenset()) -> str:
    """One figure of the front page: the image with its caption and file name, and, where the pipeline wrote the
    numbers beside it (the same name ending ``.md``), that table under the image, or a link to it where the page
    already shows it whole as one of ``sections`` (file names)."""
    from vinepaper.analysis.captions import caption

    name, text = html.escape(fig.name), caption(fig.name)
    table = fig.with_suffix(".md")
    numbers = ""
    if fig.suffix != ".md" and table.is_file():
        numbers = (f'<p class="numbers">the numbers: <a href="#{html.escape(table.stem)}">above</a> '
                   f"(<code>{html.escape(table.name)}</code>)</p>" if table.name in sections else
                   f'<details class="numbers"><summary>the numbers: <code>{html.escape(table.name)}</code></summary>'
                   f"{_markdown(table.read_text())}</details>")
    return (f'<figure><img src="figures/{name}" alt="{html.escape(text or fig.stem)}" loading="lazy"><figcaption>'
            f"{html.escape(text)} <code>{name}</code></figcaption>{numbers}</figure>")


def build_site(notebooks_dir, figures_dir, out, *, profile: str, map_source: str, seeds: dict,
               runs_dir=None, docs_dir=None, log=print) -> Path:
    """Render ``notebooks_dir/*.ipynb`` (the pipeline's executed copies) and ``figures_dir`` into the site
    ``out/`` (``index.html``, ``notebooks/<name>.html``, ``figures/``). Built beside ``out`` and swapped in
    whole, so an interrupted build leaves the previous site. Returns ``out/index.html``.

    :raises FileNotFoundError: no executed notebooks in ``notebooks_dir`` (run ``vinepaper results`` first).
    """
    from tqdm.auto import tqdm

    notebooks_dir, figures_dir, out = Path(notebooks_dir), Path(figures_dir), Path(out)
    notebooks = sorted(p for p in notebooks_dir.glob("*.ipynb") if not is_partial(p))  # not a killed job's leftover
    if not notebooks:
        raise FileNotFoundError(f"no executed notebooks in {notebooks_dir}: run `vinepaper results --profile "
                                f"{profile}` first (it builds the site itself)")
    stamp = stamp_text(profile, map_source, seeds)
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "notebooks").mkdir(parents=True)
    (tmp / "figures").mkdir()
    css = (TEMPLATE_DIR / "site.css").read_text()
    (tmp / "site.css").write_text(css)
    (tmp / "notebooks" / "site.css").write_text(css)
    for nb in tqdm(notebooks, desc="site pages", unit="page", disable=log is None):
        (tmp / "notebooks" / f"{nb.stem}.html").write_text(notebook_page(nb, stamp), encoding="utf-8")
    figures = sorted(p for p in figures_dir.glob("*") if p.suffix in FIGURE_SUFFIXES and not is_partial(p)) \
        if figures_dir.is_dir() else []
    for f in figures:
        shutil.copy2(f, tmp / "figures" / f.name)

    parts = [f"<h1>vinepaper results — profile {html.escape(profile)}</h1>",
             "<p>The executed notebooks of the results pipeline, with every figure and table they wrote. "
             "Regenerate with <code>vinepaper results --profile " + html.escape(profile) + "</code>.</p>",
             "<h2>Notebooks</h2>", "<ul>"]
    for nb in notebooks:
        title = _title(nb)
        parts.append(f'<li><a href="notebooks/{html.escape(nb.stem)}.html">{html.escape(nb.stem)}</a>'
                     f"{' — ' + html.escape(title) if title else ''}</li>")
    parts.append("</ul>")
    docs = sorted(p for p in Path(docs_dir or paths.ROOT / "docs").glob("*.md") if not is_partial(p))
    if docs:
        (tmp / "docs").mkdir()
        (tmp / "docs" / "site.css").write_text(css)
        parts += ["<h2>Documentation</h2>", "<ul>"]
        for md in docs:
            (tmp / "docs" / f"{md.stem}.html").write_text(doc_page(md, stamp), encoding="utf-8")
            first = next((line[2:].strip() for line in md.read_text().splitlines() if line.startswith("# ")), "")
            parts.append(f'<li><a href="docs/{html.escape(md.stem)}.html">{html.escape(md.stem)}</a>'
                         f"{' — ' + html.escape(first) if first else ''}</li>")
        parts.append("</ul>")
    if runs_dir is not None and Path(runs_dir).is_dir():
        body, n_runs = runs_page(runs_dir, figures_dir, notebooks_dir, profile)
        if n_runs:
            (tmp / "notebooks" / "runs.html").write_text(_page(f"vinepaper runs ({profile})", stamp,
                                                               f"<h1>Every run of profile {html.escape(profile)}</h1>"
                                                               + body), encoding="utf-8")
            parts.append(f'<p><a href="notebooks/runs.html">Every run</a>: {n_runs} runs, each with its learning '
                         "curve, test outcome and provenance.</p>")
    from vinepaper.analysis.results import campaign_table
    from vinepaper.analysis.tables import to_markdown

    camp = campaign_table()
    if len(camp):
        per = camp.groupby("profile", sort=False).agg(runs=("seed", "size"), wall_h=("wall s (recorded)", "sum"))
        intro = (f"<p>{len(camp)} committed runs over {len(per)} profiles, {per['wall_h'].sum() / 3600:.1f} h of "
                 "recorded training (a resumed run records its last stretch only). From each run's "
                 "<code>summary.json</code> and <code>eval.csv</code> in <code>pretrained/</code>.</p>")
        (tmp / "notebooks" / "campaign.html").write_text(_page(
            "vinepaper training campaign", stamp, "<h1>The training campaign: every committed run</h1>" + intro
            + _markdown(to_markdown(camp, floatfmt=".2f"))), encoding="utf-8")
        parts.append(f'<p><a href="notebooks/campaign.html">The training campaign</a>: every committed run of '
                     f"every profile ({len(camp)}), its budget, wall time and training-route success.</p>")
    shown = frozenset(name for name, _ in SECTIONS if (figures_dir / name).exists())
    for name, heading in SECTIONS:
        if name in shown:
            parts += [f'<h2 id="{name[:-3]}">{heading}</h2>', _markdown((figures_dir / name).read_text())]
    if figures:
        parts.append("<h2>Figures</h2>")
        parts += [figure_block(f, shown) for f in figures]
    (tmp / "index.html").write_text(_page(f"vinepaper results ({profile})", stamp, "\n".join(parts)), encoding="utf-8")
    atomic_write(tmp / "site.json", lambda p: Path(p).write_text(json.dumps(
        {"profile": profile, "map": map_source, "seeds": seeds, "stamp": stamp,
         "pages": [nb.stem for nb in notebooks], "figures": [f.name for f in figures]}, indent=1)))
    old = out.with_name(out.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)
    if log:
        log(f"site: {out / 'index.html'} ({len(notebooks)} notebooks, {len(figures)} figures)")
    return out / "index.html"


def _title(nb_path: Path) -> str:
    """The first markdown heading of a notebook (its title), or ''."""
    import nbformat

    for cell in nbformat.read(nb_path, as_version=4).cells:
        if cell.cell_type == "markdown":
            m = re.search(r"^#\s+(.+)$", cell.source, re.M)
            if m:
                return m.group(1).strip()
    return ""
