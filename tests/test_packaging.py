"""The files a researcher expects beside the code: a license matching the package metadata, a
citation file for the library and the paper it reproduces, and a changelog."""

from __future__ import annotations

import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_license_file_is_the_license_the_metadata_names():
    assert PROJECT["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_citation_file_cites_the_library_and_the_paper():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert str(citation["version"]) == PROJECT["version"]
    assert citation["license"] == PROJECT["license"]["text"]
    assert citation["title"].startswith(PROJECT["name"]) and citation["authors"]
    (paper,) = citation["references"]
    assert paper["doi"] == "10.1007/s00170-022-09877-8"
    assert [a["family-names"] for a in paper["authors"]] == ["Neves", "Neto"]
    assert (paper["year"], paper["volume"], paper["start"], paper["end"]) == (
        2022, 122, 4235, 4245)


def test_changelog_has_a_section_for_the_current_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"\n## [{PROJECT['version']}]" in text
