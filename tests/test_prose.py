"""Numbers about results in README.md and docs/ are quoted from figures/ by generated blocks, never typed."""

from __future__ import annotations

import pytest

from tests.conftest import ROOT
from vinepaper import paths
from vinepaper.analysis import prose


@pytest.mark.parametrize("doc", prose.DOCUMENTS)
def test_every_generated_block_says_what_its_figure_file_says(doc):
    assert prose.stale(ROOT / doc) == [], "run `python -m vinepaper.analysis.prose` (or vinepaper results)"


def test_the_readme_quotes_table1_and_the_benchmark():
    srcs = [src for src, _ in prose.blocks(ROOT / "README.md")]
    assert {"figures/table1.md", "figures/findings.md", "figures/benchmark_legs_finished_summary.md"} <= set(srcs)


def test_a_changed_figure_makes_its_block_stale_and_sync_rewrites_it(tmp_path):
    (tmp_path / "figures").mkdir()
    src = tmp_path / "figures" / "t.md"
    src.write_text("profile quick, seeds [0]\n\n| a | b |\n|---|---|\n| 1 | 2 |\n")
    doc = tmp_path / "README.md"
    doc.write_text("intro\n\n" + prose.BEGIN.format(src="figures/t.md") + "\n| a | b |\n|---|---|\n| 1 | 3 |\n"
                   + prose.END + "\n\nafter\n")
    assert prose.stale(doc, tmp_path) == ["figures/t.md"]
    assert prose.sync(doc, tmp_path) == ["figures/t.md"]
    text = doc.read_text()
    assert "| 1 | 2 |" in text and "| 1 | 3 |" not in text and "*profile quick, seeds [0]*" in text
    assert text.startswith("intro\n\n") and text.endswith("\n\nafter\n")
    assert prose.stale(doc, tmp_path) == [] and prose.sync(doc, tmp_path) == []
    src.unlink()
    assert prose.stale(doc, tmp_path) == ["figures/t.md"]
    with pytest.raises(FileNotFoundError, match="figures/t.md"):
        prose.sync(doc, tmp_path)


def test_the_weighted_astar_numbers_docs_quote_are_those_of_the_baselines_table():
    """docs/model.md and data/README.md name W-A*'s numbers on the test crops in prose; they must be the results
    step's."""
    import re

    import pandas as pd

    table = pd.read_csv(paths.FIGURES / "03_baselines_metrics.csv", dtype={"scenario": str})
    wa = table[table["planner"] == "weighted_astar"].set_index("scenario")
    text = (paths.ROOT / "docs" / "model.md").read_text()
    data_readme = (paths.DATA / "README.md").read_text()
    quoted = [("2", re.search(r"\): ([\d.]+) m, ([\d.]+) %, ([\d.]+) % here", text)),
              ("1", re.search(r"on Scenario 1's crop weighted A\* gives ([\d.]+) m, ([\d.]+) %, ([\d.]+) %", text)),
              ("2", re.search(r"here ([\d.]+) m, ([\d.]+) %, ([\d.]+) %", data_readme))]
    for scen, m in quoted:
        assert m, f"docs/model.md no longer quotes scenario {scen}'s W-A* row"
        got = [float(x) for x in m.groups()]
        want = [wa.loc[scen, f"geo_{k}"] for k in ("path_length_m", "avg_impassability_pct", "max_impassability_pct")]
        assert got == [round(w, 2) for w in want], (scen, got, want)


def test_the_readme_is_short_and_every_page_it_links_exists():
    import re

    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    assert {"docs/model.md", "docs/pipeline.md", "docs/training.md", "docs/results.md"} <= set(links)
    for link in links:
        assert link.startswith("http") or (ROOT / link).exists(), link
    for doc in sorted((ROOT / "docs").glob("*.md")):  # and the pages' links to each other
        for link in re.findall(r"\]\(([^)#:]+\.md)(?:#[^)]*)?\)", doc.read_text()):
            assert (doc.parent / link).exists(), (doc.name, link)


def test_the_model_documents_numbers_of_the_test_crops_are_notebook_03s():
    """docs/model.md explains how the test crops were chosen with weighted A*'s route on each (length, mean and
    peak impassability): those numbers are notebook 03's, as committed in figures/03_baselines_metrics.csv."""
    import re

    import pandas as pd

    text = (ROOT / "docs" / "model.md").read_text()
    wa = pd.read_csv(ROOT / "figures" / "03_baselines_metrics.csv")
    wa = wa[wa["planner"] == "weighted_astar"].set_index("scenario")
    quoted = {1: re.search(r"on Scenario 1's crop weighted A\* gives ([\d.]+) m, ([\d.]+) %, ([\d.]+) %", text),
              2: re.search(r"\): ([\d.]+) m, ([\d.]+) %, ([\d.]+) % here", text)}
    for scen, m in quoted.items():
        assert m, f"docs/model.md no longer quotes weighted A*'s route on scenario {scen}: update this test"
        row = wa.loc[scen]
        want = (row["geo_path_length_m"], row["geo_avg_impassability_pct"], row["geo_max_impassability_pct"])
        assert [float(v) for v in m.groups()] == [round(float(w), 2) for w in want], scen


def test_the_model_documents_share_of_impassable_cells_is_the_maps(aerial_path):
    import re

    import numpy as np

    from vinepaper.sim.terrain import load_passability

    text = (ROOT / "docs" / "model.md").read_text()
    m = re.search(r"About ([\d.]+) % of the aerial map's\s+cells are exactly 1.0", text)
    assert m, "docs/model.md no longer quotes the share of impassable cells: update this test"
    grid = load_passability(aerial_path).grid
    assert float(m.group(1)) == round(100 * float(np.mean(grid == 1.0)), 1)


def test_the_results_pages_counts_of_the_benchmark_are_data_benchmark_jsons():
    """docs/results.md introduces the scenario benchmark with its counts of crops, vineyards and legs and its
    crops' sizes: they are data/benchmark.json's."""
    import json
    import re

    text = (ROOT / "docs" / "results.md").read_text()
    bench = json.loads((ROOT / "data" / "benchmark.json").read_text())
    m = re.search(r"\*\*(\d+) aerial crops\*\* of (\d+) and (\d+) cells in the held-out region\s+\((\d+) legs\) and "
                  r"\*\*(\d+) synthetic vineyards\*\* .*? \((\d+) legs\)", text, re.S)
    assert m, "docs/results.md no longer counts the benchmark's scenarios and legs: update this test"
    legs = {kind: sum(len(sc["waypoints"]) - 1 for sc in bench[kind].values()) for kind in ("aerial", "synthetic")}
    assert [int(v) for v in m.groups()] == [len(bench["aerial"]), *bench["rules"]["sizes"], legs["aerial"],
                                            len(bench["synthetic"]), legs["synthetic"]]
