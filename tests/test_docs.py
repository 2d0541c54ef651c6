"""The documentation stays true to the tree: links resolve, named commands exist."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from service.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
GUIDE = ROOT / "docs" / "user-guide.md"

# [text](target) — inline Markdown links; the target up to whitespace or ')'
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
# `shm WORD` at a command position: start of a line (after an optional "$ "), or in code
SHM = re.compile(r"(?:^|[\s`(|;&$])shm ([a-z][a-z-]*)", re.MULTILINE)


def _relative_links(text: str) -> list[str]:
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # http:, https:, mailto:, in-page anchors
        out.append(target.split("#", 1)[0])
    return out


def _subcommands(parser: argparse.ArgumentParser) -> set[str]:
    names: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            names |= set(action.choices)
    return names


def test_the_doc_files_exist():
    names = {p.name for p in DOCS}
    assert {"README.md", "user-guide.md", "reliability.md", "api.md"} <= names


@pytest.mark.parametrize("doc", DOCS, ids=[p.relative_to(ROOT).as_posix() for p in DOCS])
def test_every_relative_link_points_to_an_existing_file(doc):
    text = doc.read_text(encoding="utf-8")
    missing = [t for t in _relative_links(text) if t and not (doc.parent / t).exists()]
    assert missing == [], f"{doc.name}: links to missing files {missing}"


def test_readme_indexes_every_doc():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    linked = {Path(t).name for t in _relative_links(readme)}
    unlinked = [p.name for p in (ROOT / "docs").glob("*.md") if p.name not in linked]
    assert unlinked == [], f"README.md's documentation index misses {unlinked}"


def test_every_shm_subcommand_in_the_user_guide_exists():
    named = set(SHM.findall(GUIDE.read_text(encoding="utf-8")))
    assert {"demo", "ingest", "identify", "calibrate", "static", "modes"} <= named
    known = _subcommands(build_parser())
    assert named - known == set(), f"user-guide.md names unknown commands {named - known}"


def test_link_and_command_patterns_find_what_they_should():
    """The checks above cannot pass vacuously: the patterns see links and commands."""
    text = "see [a](docs/a.md#x), [b](https://e.org) and [c](#here)\n$ shm nosuch --x\n"
    assert _relative_links(text) == ["docs/a.md"]
    assert SHM.findall(text) == ["nosuch"]
    assert "nosuch" not in _subcommands(build_parser())
