"""The README and docs/: the README's shape, its Python blocks run, every relative link resolves."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from problems import ROOT

README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def _anchors(text: str) -> set[str]:
    """GitHub's anchors of a Markdown file's headings."""
    out = set()
    for heading in re.findall(r"^#+ (.+)$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", "")).replace(" ", "-")
        out.add(slug)
    return out


def test_readme_opens_with_the_two_commands_and_fits_on_a_page():
    text = README.read_text()
    lines = text.splitlines()
    assert len(lines) <= 250
    first = re.search(r"```\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert first == ["pip install -e . && cyclic-arm demo", 'pip install -e ".[test]" && pytest']


@pytest.mark.parametrize("index", range(len(_blocks(README.read_text(), "python"))))
def test_readme_python_blocks_run(index, tmp_path):
    code = _blocks(README.read_text(), "python")[index]
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []  # a block writes only into its own temporary directory


@pytest.mark.parametrize("doc", [README, *DOCS], ids=lambda p: p.name)
def test_every_relative_link_resolves(doc):
    text = doc.read_text()
    bad = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://|mailto:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if not dest.exists():
            bad.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest.read_text()):
            bad.append(target)
    assert bad == []


def test_every_doc_is_reachable_from_the_readme_in_one_click():
    linked = {(README.parent / t.partition("#")[0]).resolve() for t in LINK.findall(README.read_text())}
    assert [d.name for d in DOCS if d.resolve() not in linked] == []
