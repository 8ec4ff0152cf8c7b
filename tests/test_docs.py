"""The documentation: its links resolve, its examples run, and it speaks of the software only.

- Every relative link in README.md and docs/*.md names an existing file, and every ``#anchor``
  an existing heading of that file (GitHub's slugs).
- The README's ```python blocks run (in a temporary directory), and so do the docstring examples
  of the modules in ``DOCTEST_MODULES`` (doctest, as numpy does).
- No file names a numbered work item or a round of work ("issue 12", "session 9", "item 1 of"):
  a reader of the repository has no use for them; a document says what a thing does and why.
"""

from __future__ import annotations

import doctest
import importlib
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: Guides that are linked to but still being written: a link to one of them may name a missing
#: file until it lands; once it exists, its links and anchors are checked like any other. Remove
#: a name when its guide has landed.
PENDING: set[str] = set()

#: Modules whose docstring examples are part of the test suite (each example well under 1 s).
DOCTEST_MODULES = [
    "taichi_fish",
    "taichi_fish.model.shape",
    "taichi_fish.model.basis",
    "taichi_fish.flow.stream",
    "taichi_fish.running.result",
    "taichi_fish.running.config",
]

# --- numbered work items ---------------------------------------------------------------------
# "issue 12", "Issue #12", "issue-12", "issues 12 and 15", "session 9", "session10" (an identifier),
# "round 2", "item 1", "items 1 and 5", "work item". Not "--rounds 30" or "best of 2 rounds" (a
# count of repetitions), not "around 3" or "background 2" (the look-behind wants a word start or
# an identifier's separator).
_WORK_ITEM = re.compile(
    r"(?<![a-z0-9])(?:issues?|sessions?|round|items?)[\s_#:-]*(?:no\.?\s*)?\d+"
    r"|(?<![a-z0-9])work[\s_-]*items?(?![a-z])",
    re.IGNORECASE,
)


def work_item_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line of ``text`` that names a numbered work item."""
    return [(i, line.strip()) for i, line in enumerate(text.splitlines(), 1)
            if _WORK_ITEM.search(line)]


@pytest.mark.parametrize("line", [
    "see issue 12", "Issue #12 fixed it", "issues 12 and 15", "(issue-5 targets)", "session 9's code",
    "results.json key host_vs_commit_fig4_session10", "SESSION 3", "round 2 of the speed work",
    "item 1 of the list", "items 1 and 5", "the fourth work item", "def test_issue15_speed():",
    "Issue No. 4",
])
def test_the_checker_finds_work_items(line: str) -> None:
    assert work_item_lines(f"first line\n{line}\nlast line") == [(2, line)]


@pytest.mark.parametrize("line", [
    "python benchmarks/pair_loop.py --rounds 30", "best of 2 rounds", "around 3 units",
    "the background 2 s", "a known issue: the wake is chaotic", "each session of the sweep",
    "a line item", "rounding to 10 digits", "the items of MODEL.md section 9",
])
def test_the_checker_passes_ordinary_text(line: str) -> None:
    assert work_item_lines(line) == []


def _tracked_text_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: walk the tree
        out = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
               and ".git" not in p.parts]
    keep = (".md", ".py", ".toml", ".json", ".txt", ".cfg", ".yml", ".yaml")
    return [ROOT / p for p in out if p.endswith(keep) and (ROOT / p).is_file()]


def _work_items_in(paths: list[Path]) -> list[str]:
    found = []
    for path in paths:
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found += [f"{path.relative_to(ROOT)}:{i}: {line[:100]}" for i, line in work_item_lines(text)]
    return found


def test_documents_name_no_work_items() -> None:
    found = _work_items_in(DOCS)
    assert not found, "numbered work items in the documents:\n" + "\n".join(found)


def test_repository_names_no_work_items() -> None:
    """Every tracked text file: code, comments, docstrings, test names, scenario files and the
    keys of benchmarks/results.json (read as text, so keys and values alike)."""
    files = [p for p in _tracked_text_files() if p != Path(__file__).resolve()]  # not the
    assert len(files) > 50  # checker's own examples above; the walk found the repository
    found = _work_items_in(files)
    assert not found, f"{len(found)} lines name numbered work items:\n" + "\n".join(found[:40])


# --- links -----------------------------------------------------------------------------------
_LINK = re.compile(r"(?<!\!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def github_slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped (letters, digits,
    '_' , '-' and spaces kept, any script), spaces to '-'."""
    text = re.sub(r"`|\*\*|__", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link keeps its text
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading's slug in ``path`` (repeated headings get -1, -2, ... as on GitHub)."""
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.MULTILINE):
        slug = github_slug(m.group(1))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def test_github_slug() -> None:
    assert github_slug("Forces, torque and power") == "forces-torque-and-power"
    assert github_slug("`kernels.py` (N = 1e3–3e4)") == "kernelspy-n--1e33e4"
    assert github_slug("5. Cross-checks (tests/test_loads.py)") == "5-cross-checks-teststest_loadspy"


def _links(path: Path) -> list[str]:
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)  # inline code is not a link
    return [a or b for a, b in _LINK.findall(text)]


def broken_links(doc: Path, root: Path = ROOT) -> list[str]:
    """Every relative link of ``doc`` whose file is missing, or whose ``#anchor`` names no heading
    of that file (web links are not followed; links to the ``PENDING`` guides may be missing)."""
    bad = []
    for link in _links(doc):
        if re.match(r"[a-z][a-z0-9+.-]*:", link, re.IGNORECASE):  # http:, https:, mailto:
            continue
        target, _, anchor = link.partition("#")
        dest = (doc.parent / target).resolve() if target else doc
        rel = dest.relative_to(root).as_posix() if dest.is_relative_to(root) else str(dest)
        if not dest.exists():
            if rel not in PENDING:
                bad.append(f"{link}: no file {rel}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{link}: no heading #{anchor} in {rel}")
    return bad


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc: Path) -> None:
    bad = broken_links(doc)
    assert not bad, f"{doc.name}: broken links:\n" + "\n".join(bad)


def test_the_link_checker_sees_broken_links(tmp_path: Path) -> None:
    doc = tmp_path / "a.md"
    (tmp_path / "b.md").write_text("# Sweeps and clusters\n\n## Sweeps and clusters\n", encoding="utf-8")
    doc.write_text("[ok](b.md#sweeps-and-clusters) [gone](c.md) [bad](b.md#nope) "
                   "[again](b.md#sweeps-and-clusters-1) `[code](x.md)` [web](https://example.org) "
                   "![pic](missing.png)\n", encoding="utf-8")
    assert _links(doc) == ["b.md#sweeps-and-clusters", "c.md", "b.md#nope", "b.md#sweeps-and-clusters-1",
                           "https://example.org", "missing.png"]
    assert broken_links(doc, tmp_path) == ["c.md: no file c.md", "b.md#nope: no heading #nope in b.md",
                                           "missing.png: no file missing.png"]


# --- examples that run -----------------------------------------------------------------------
def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", path.read_text(encoding="utf-8"),
                      re.MULTILINE | re.DOTALL)


def test_readme_python_snippets_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = _python_blocks(ROOT / "README.md")
    assert blocks, "the README has no ```python block"
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"__name__": "__readme__"})


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, verbose=False, report=True)
    assert result.attempted > 0, f"{name} has no docstring examples"
    assert result.failed == 0, f"{result.failed} docstring examples of {name} failed (printed above)"


def test_readme_commands_are_the_documented_ones() -> None:
    """The README opens with the two commands a newcomer runs; the files they name exist."""
    head = (ROOT / "README.md").read_text(encoding="utf-8").split("\n## ")[0]
    assert "pip install -e . && taichi-fish run scenarios/forward.toml --out out/forward" in head
    assert 'pip install -e ".[test]" && python -m pytest -q' in head
    assert (ROOT / "scenarios" / "forward.toml").is_file()
    assert os.path.isfile(ROOT / "pyproject.toml")
