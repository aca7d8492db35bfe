"""The documentation: the MkDocs site builds in strict mode, every page is in the nav, and
the README stays short with links that resolve."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
README_MAX_LINES = 300

# [text](target) and ![alt](target), target up to a space or ')'
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def nav_pages(nav) -> list[str]:
    """Every page path of a MkDocs nav (a list of paths, {title: path} or {title: [...]})."""
    if isinstance(nav, str):
        return [] if re.match(r"^[a-z]+://", nav) else [nav]
    if isinstance(nav, list):
        return [page for item in nav for page in nav_pages(item)]
    if isinstance(nav, dict):
        return [page for value in nav.values() for page in nav_pages(value)]
    raise AssertionError(f"mkdocs.yml: nav entries must be paths, lists or maps, got {nav!r}")


def relative_links(markdown: str) -> list[str]:
    """Relative link targets of a Markdown text (code blocks left out)."""
    text = FENCE.sub("", markdown)
    return [t for t in LINK.findall(text) if not re.match(r"^([a-z][a-z0-9+.-]*:|#|/)", t)]


def heading_anchors(markdown: str) -> set[str]:
    """The ids MkDocs (Python-Markdown's toc) gives the headings of a page."""
    from markdown.extensions.toc import slugify

    text = FENCE.sub("", markdown)
    return {slugify(h.strip(), "-") for h in re.findall(r"^#{1,6} (.+)$", text, re.MULTILINE)}


def test_site_builds_in_strict_mode(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"), "-d", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    # the hook brought the files outside docs/ that the pages link to into the site
    for path in ("table1/index.html", "reports/table1.png", "reports/motor_ablation/index.html",
                 "data/raw/index.html"):
        assert (tmp_path / path).is_file(), f"{path} missing from the built site"
    html = (tmp_path / "table1" / "index.html").read_text()
    assert 'src="../reports/table1.png"' in html


def test_every_page_is_in_the_nav():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    assert config["docs_dir"] == "docs"
    listed = nav_pages(config["nav"])
    pages = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))
    assert sorted(set(listed)) == sorted(listed), f"pages listed twice in the nav: {listed}"
    assert not set(listed) - set(pages), f"nav names missing pages: {sorted(set(listed) - set(pages))}"
    assert not set(pages) - set(listed), f"pages not in mkdocs.yml's nav: {sorted(set(pages) - set(listed))}"


def test_readme_is_short_and_its_links_resolve():
    text = (ROOT / "README.md").read_text()
    lines = text.count("\n") + (not text.endswith("\n"))
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines, at most {README_MAX_LINES}"
    links = relative_links(text)
    assert links, "README.md links to nothing"
    for link in links:
        path, _, anchor = link.partition("#")
        target = (ROOT / path).resolve()
        assert target.exists(), f"README.md links to {link}, but {path} does not exist"
        if anchor and target.suffix == ".md":
            assert anchor in heading_anchors(target.read_text()), f"README.md links to {link}: no such heading"
