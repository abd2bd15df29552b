"""The results site's front page, built from a handful of files (the pipeline's own site is checked in
tests/test_pipeline.py and in a real browser)."""

import nbformat

from vinepaper.experiments.site import build_site

PNG = b"\x89PNG\r\n\x1a\n"  # the site copies figures, it never decodes them


def test_a_figure_shows_its_numbers_under_it_and_the_statistics_are_tables_on_the_front_page(tmp_path):
    notebooks, figures = tmp_path / "notebooks", tmp_path / "figures"
    notebooks.mkdir()
    figures.mkdir()
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# Results")]),
                   notebooks / "06_results.ipynb")
    (figures / "stats_iqm.png").write_bytes(PNG)
    (figures / "stats_iqm.md").write_text("| agent | IQM |\n|---|---|\n| recurrent SAC | 0.515 |\n")
    (figures / "stats_probability_of_improvement.md").write_text("| X | Y | P(X > Y) |\n|---|---|---|\n"
                                                                   "| recurrent SAC | PPO | 0.713 |\n")
    (figures / "fig1_map.png").write_bytes(PNG)
    # what a job killed mid-write leaves behind (an atomic write's temporary files): never a page or a figure
    (notebooks / ".01_robot_model.ipynb.x1y2.partial.ipynb").write_text("")
    (figures / ".fig2.png.a1b2.partial.png").write_bytes(b"")
    index = build_site(notebooks, figures, tmp_path / "site", profile="smoke", map_source="synthetic", seeds={},
                       docs_dir=tmp_path / "no-docs", log=None)
    page = index.read_text()

    def block(name):
        start = page.index(f'src="figures/{name}"')
        return page[start:page.index("</figure>", start)]

    assert "partial" not in page
    iqm = block("stats_iqm.png")  # its numbers are a section of the page: linked, not shown twice
    assert 'href="#stats_iqm"' in iqm and "stats_iqm.md" in iqm and "0.515" not in iqm
    assert page.count("0.515") == 1 and 'id="stats_iqm"' in page
    (figures / "03_step_responses.png").write_bytes(PNG)  # numbers that are no section: under the figure
    (figures / "03_step_responses.md").write_text("| t | v |\n|---|---|\n| 1 | 0.25 |\n")
    page = build_site(notebooks, figures, tmp_path / "site", profile="smoke", map_source="synthetic", seeds={},
                      docs_dir=tmp_path / "no-docs", log=None).read_text()
    steps = block("03_step_responses.png")
    assert "<table>" in steps and "0.25" in steps
    assert "<table>" not in block("fig1_map.png")  # no numbers beside it: none shown
    poi = page[page.index("Probability of improvement"):]
    assert "<table>" in poi and "0.713" in poi.split("</table>")[0]


def test_paths_of_the_building_machine_are_stripped_and_tex_becomes_mathml():
    from vinepaper import paths
    from vinepaper.experiments.site import strip_paths, tex_to_mathml

    text = f"saved {paths.ROOT}/figures/x.png and /tmp/pytest-of-root/run/y.csv; see https://example.org/a/b"
    out = strip_paths(text)
    assert out == "saved figures/x.png and …/y.csv; see https://example.org/a/b"
    md = tex_to_mathml("speed $v = 2 (1 - T)$ and `$not math$` and $$\\frac{a}{b}$$")
    assert "<math" in md and "$v" not in md and "`$not math$`" in md and "$$" not in md


def test_the_runs_page_shows_each_runs_own_learning_curve_not_another_profiles(tmp_path):
    from vinepaper.experiments.site import runs_page
    from vinepaper.paths import RunId

    runs, figures = tmp_path / "quick", tmp_path / "figures"
    (runs / "sac-seed1").mkdir(parents=True)
    (runs / "ppo-seed0").mkdir()
    figures.mkdir()
    (figures / f"{RunId('quick', 'sac', 1).figure_stem}.png").write_bytes(PNG)
    (figures / f"{RunId('paper', 'ppo', 0).figure_stem}.png").write_bytes(PNG)  # the paper profile's PPO, seed 0
    body, n = runs_page(runs, figures, tmp_path / "notebooks")
    assert n == 2 and "04_train_quick_sac_seed1.png" in body
    assert "04_train_paper_ppo_seed0" not in body  # the quick PPO run has no curve of its own here
    elsewhere = tmp_path / "my-runs"  # runs kept in a folder not named after their profile
    runs.rename(elsewhere)
    body, _ = runs_page(elsewhere, figures, tmp_path / "notebooks", profile="quick")
    assert "04_train_quick_sac_seed1.png" in body
