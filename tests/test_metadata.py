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


def test_the_readmes_software_citation_says_what_citation_cff_says():
    import re

    import yaml

    cff = yaml.safe_load((paths.ROOT / "CITATION.cff").read_text())
    bib = (paths.ROOT / "README.md").read_text().split("```bibtex", 1)[1].split("```", 1)[0]
    entry = bib[bib.index("@software{"):]
    field = {k: v for k, v in re.findall(r"^\s*(\w+)\s*=\s*\{(.*)\},?$", entry, re.M)}
    assert field["title"] == cff["title"].replace('"', "")
    assert field["version"] == str(cff["version"]) and field["license"] == cff["license"]
    assert field["author"] == "{" + cff["authors"][0]["name"] + "}"
    paper = bib[bib.index("@article{"):bib.index("@software{")]
    assert cff["preferred-citation"]["title"] in paper
    import unicodedata

    def fold(text):  # accents off, TeX's accent commands and braces off: Z{\'u}bek and Zúbek are both zubek
        text = re.sub(r"\\[\'\"`^~v]\{?(\w)\}?", r"\1", text).replace("{", "").replace("}", "")
        return "".join(c for c in unicodedata.normalize("NFKD", text) if not unicodedata.combining(c)).lower()

    for a in cff["preferred-citation"]["authors"]:
        assert fold(a["family-names"]) in fold(paper) and fold(a["given-names"]) in fold(paper), a
