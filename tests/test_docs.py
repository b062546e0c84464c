"""The README stays a front page and agrees with the documentation pages.

``mkdocs build --strict`` (in .ci/run) checks the site's links, anchors and docstrings; these
checks need no mkdocs and run in the default test run.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
SB3_HEADING = "### The pretrained policy in plain Stable-Baselines3"


def _python_block(path: Path, heading: str) -> str:
    section = path.read_text().split(heading, 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert len(blocks) == 1, f"{path.name}: the section {heading!r} must hold one python example"
    return blocks[0]


def test_readme_is_a_front_page() -> None:
    assert len(README.read_text().splitlines()) <= 200


def test_readme_links_exist() -> None:
    text = README.read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links
    for link in links:
        if re.match(r"[a-z]+://", link):
            continue
        target = link.split("#", 1)[0]
        assert (ROOT / target).exists(), f"README.md links to {link}, which does not exist"


def test_plain_sb3_example_is_the_readme_one() -> None:
    # tests/env/test_readme_example.py runs the README's copy; the page's must be the same.
    assert _python_block(DOCS / "libraries.md", SB3_HEADING) == _python_block(README, SB3_HEADING)


def test_every_page_is_in_the_site_navigation() -> None:
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())

    def pages(nav: object) -> list[str]:
        if isinstance(nav, str):
            return [nav]
        if isinstance(nav, list):
            return [p for item in nav for p in pages(item)]
        if isinstance(nav, dict):
            return [p for value in nav.values() for p in pages(value)]
        return []

    listed = set(pages(config["nav"]))
    present = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert present <= listed, f"pages missing from the nav of mkdocs.yml: {present - listed}"
    assert listed <= present, f"nav entries without a page: {listed - present}"
