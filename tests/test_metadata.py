"""The companion's metadata: a license matching pyproject, a CITATION.cff that follows the Citation File Format
1.2.0 (its required keys and types), a changelog, and a BibTeX entry for the paper."""

from __future__ import annotations

import tomllib

import yaml

from vinepaper import paths

PAPER_TITLE = "Dynamics-aware local trajectory control of a tracked vineyard robot via deep reinforcement learning"


def test_license_matches_pyproject():
    meta = tomllib.loads((paths.ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"]["text"] == "MIT"
    assert (paths.ROOT / "LICENSE").read_text().startswith("MIT License")


def _person_or_entity(a) -> bool:
    return isinstance(a, dict) and (isinstance(a.get("family-names"), str) or isinstance(a.get("name"), str))


def test_citation_cff_follows_the_format():
    cff = yaml.safe_load((paths.ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    for key in ("cff-version", "message", "title", "authors"):  # required by CFF 1.2.0
        assert key in cff, key
    assert cff["cff-version"] == "1.2.0" and cff["type"] in ("software", "dataset")
    assert cff["authors"] and all(_person_or_entity(a) for a in cff["authors"])
    meta = tomllib.loads((paths.ROOT / "pyproject.toml").read_text())["project"]
    assert cff["version"] == meta["version"] and cff["license"] == "MIT"
    pref = cff["preferred-citation"]
    assert pref["type"] == "article" and pref["title"] == PAPER_TITLE
    assert len(pref["authors"]) == 7 and all(_person_or_entity(a) for a in pref["authors"])
    allowed = {"cff-version", "message", "title", "authors", "type", "version", "license", "keywords",
               "preferred-citation", "references", "abstract", "date-released", "doi", "repository-code", "url"}
    assert set(cff) <= allowed, set(cff) - allowed


def test_changelog_and_bibtex():
    assert (paths.ROOT / "CHANGELOG.md").read_text().startswith("# Changelog")
    readme = (paths.ROOT / "README.md").read_text()
    assert "```bibtex" in readme and PAPER_TITLE in readme.split("```bibtex", 1)[1]
