"""
The documentation keeps its promises: every ``python`` block of the README and of ``docs/`` runs as written
(each in a fresh namespace, in an empty working folder), and every relative link points to a file, and to a
heading of it when it names one.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md"), *(ROOT / "results").glob("*/*.md")])
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.MULTILINE | re.DOTALL)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def snippets() -> list[tuple[str, int, str]]:
    """:return: (page, line, code) of every ``python`` block of the README and ``docs/``."""
    found = []
    for page in PAGES:
        if page.parts[len(ROOT.parts)] == "results":
            continue  # generated reports hold no code to run
        text = page.read_text()
        for match in FENCE.finditer(text):
            if match.group(1) == "python":
                line = text.count("\n", 0, match.start()) + 2
                found.append((str(page.relative_to(ROOT)), line, match.group(2)))
    return found


def heading_anchor(heading: str) -> str:
    """:return: The anchor GitHub gives a markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = FENCE.sub("", page.read_text())
    return {heading_anchor(line.lstrip("#")) for line in text.splitlines() if line.startswith("#")}


@pytest.mark.parametrize(("page", "line", "code"), [pytest.param(*s, id=f"{s[0]}:{s[1]}") for s in snippets()])
def test_snippet_runs_as_written(page, line, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{page}:{line}", "exec"), {"__name__": "__main__"})


def test_there_are_snippets_on_the_readme_and_the_python_page():
    pages = {page for page, _, _ in snippets()}
    assert {"README.md", "docs/python-api.md"} <= pages


def broken_links(page: Path) -> list[str]:
    """:return: The relative links of ``page`` (outside code blocks) to a missing file or heading, with why."""
    broken = []
    for target in LINK.findall(FENCE.sub("", page.read_text())):
        if re.match(r"[a-z]+:", target):
            continue  # a web address
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.is_file():
            broken.append(f"{target} (no such file)")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            broken.append(f"{target} (no such heading)")
    return broken


def test_every_relative_link_points_to_a_file_and_heading():
    broken = [f"{page.relative_to(ROOT)}: {link}" for page in PAGES for link in broken_links(page)]
    assert not broken, "\n".join(broken)


def test_the_link_check_finds_a_missing_file_and_a_missing_heading(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "# A title: `b`\n\n[ok](page.md#a-title-b) [top](#a-title-b) [web](https://example.org/x.md)\n"
        "[gone](missing.md) [bad](page.md#nothing)\n```\n[in code](missing.md)\n```\n"
    )
    assert broken_links(page) == ["missing.md (no such file)", "page.md#nothing (no such heading)"]
