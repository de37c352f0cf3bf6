"""The README is a front page (what flexsense is, the two commands, the tours, links) and
its links lead to files of the repository; the rest of the documentation is in docs/,
built by ``mkdocs build --strict`` in CI."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def test_the_readme_is_a_front_page():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    for marker in ("main-command", "test-command", "tour", "tour-init", "docs-command"):
        assert f"<!-- {marker} -->\n```\n" in text, marker


def test_the_readme_s_links_lead_to_files():
    text = README.read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if not link.startswith(("http://", "https://"))]
    assert local, "the README links to the documentation"
    missing = [link for link in local if not (ROOT / link).is_file()]
    assert missing == []


def test_every_page_of_docs_is_in_the_site_s_navigation():
    """mkdocs warns (an error under --strict) about a page left out; this says which
    without mkdocs installed."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = sorted(p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md"))
    assert [p for p in pages if f": {p}" not in nav] == []
