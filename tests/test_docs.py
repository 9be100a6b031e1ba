"""The documentation: README.md and docs/*.md link only to files and headings that exist, cite nothing
outside the repository, the code's design references name sections of docs/design.md, and the numbers
and example shown match results/ and what the code does."""

from __future__ import annotations

import csv
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
#: Folders that are not the repository's own text (caches, build output, local runs).
SKIPPED_DIRS = {".git", "build", "runs", "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache", ".venv"}
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
IMAGE_TAG = re.compile(r"<img\s[^>]*src=\"([^\"]+)\"")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$", re.M)
DESIGN_CITE = re.compile(r"docs/design\.md §(\d+)")


def _prose(text: str) -> str:
    """Markdown without its code blocks (whose brackets are code, not links)."""
    return FENCE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: its text, lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "")
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(page: pathlib.Path) -> set[str]:
    """The anchors of every heading of ``page`` (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    result = set()
    for _, heading in HEADING.findall(_prose(page.read_text(encoding="utf-8"))):
        base = slug(heading)
        n = seen.get(base, 0)
        seen[base] = n + 1
        result.add(base if n == 0 else f"{base}-{n}")
    return result


def links(page: pathlib.Path) -> list[str]:
    """Every link and image target of ``page`` outside code blocks and code spans."""
    prose = CODE_SPAN.sub("", _prose(page.read_text(encoding="utf-8")))
    return LINK.findall(prose) + IMAGE_TAG.findall(prose)


def test_the_link_parser_reads_links_images_and_anchors(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        '# A `code` title: §1 here\n## Repeated\n## Repeated\n[a](x.md#y) ![b](img/c.png "t") `[d](not)`\n'
        '<img src="e.png">\n```\n[f](code)\n```\n'
    )
    assert links(page) == ["x.md#y", "img/c.png", "e.png"]
    assert anchors(page) == {"a-code-title-1-here", "repeated", "repeated-1"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_resolves(page):
    broken = []
    for target in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path_part, _, anchor = target.partition("#")
        path = (page.parent / path_part).resolve() if path_part else page
        if not path.is_relative_to(ROOT) or not path.exists():
            broken.append(f"{target}: no such file in the repository")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(f"{target}: no heading with anchor #{anchor} in {path.relative_to(ROOT)}")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def _repository_files() -> list[pathlib.Path]:
    """The files git tracks (or, outside a git checkout, every file not in :data:`SKIPPED_DIRS`)."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode == 0 and listed.stdout:
        return [ROOT / name for name in listed.stdout.split("\0") if name]
    return [
        path
        for path in ROOT.rglob("*")
        if not (SKIPPED_DIRS & set(path.relative_to(ROOT).parts) or path.parent.name.endswith(".egg-info"))
    ]


def _repository_text() -> dict[pathlib.Path, str]:
    files = {}
    for path in _repository_files():
        if not path.is_file() or path.stat().st_size > 2**20:
            continue
        try:
            files[path] = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # models, pickles, figures
            continue
    return files


def test_no_file_cites_anything_outside_the_repository():
    outside = ("../" + "shared", "/work/" + "shared")
    found = [
        f"{path.relative_to(ROOT)}: {needle}"
        for path, text in _repository_text().items()
        for needle in outside
        if needle in text
    ]
    assert not found


def test_design_references_point_into_docs():
    """Outside docs/, the design page is cited by its path in the repository, docs/design.md."""
    name = "design" + ".md"
    stray = [
        f"{path.relative_to(ROOT)}: ...{text[max(0, i - 30) : i + 10]!r}"
        for path, text in _repository_text().items()
        if path.parent != ROOT / "docs"
        for i in (m.start() for m in re.finditer(re.escape(name), text))
        if text[max(0, i - 5) : i] != "docs/"
    ]
    assert not stray


def test_every_cited_design_section_exists():
    cited = {n for text in _repository_text().values() for n in DESIGN_CITE.findall(text)}
    sections = set(re.findall(r"^## §(\d+) ", (ROOT / "docs/design.md").read_text(encoding="utf-8"), re.M))
    assert cited == {"1", "2", "3", "4", "5", "6"}
    assert cited <= sections


def _table_rows(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("|---")]


@pytest.mark.parametrize("source", ["leaderboard.md", "robustness.md"])
def test_results_page_tables_are_the_results_files(source):
    """docs/results.md shows the leaderboard's rows and the robustness verdicts exactly as results/ has them."""
    text = (ROOT / "results" / source).read_text(encoding="utf-8")
    rows = _table_rows(text.split("## Every perturbation")[0])  # robustness.md: the verdicts, not every row
    shown = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    missing = [row for row in rows if row not in shown]
    assert rows and not missing


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def test_readme_results_summary_matches_the_leaderboard():
    with open(ROOT / "results" / "leaderboard.csv", newline="") as f:
        board = {
            (r["controller"], r["task"]): r
            for r in csv.DictReader(f)
            if r["preview_model"] == "geometry" and r["backend"] == "pybullet" and r["preview_steps"] == "5"
        }
    with open(ROOT / "results" / "paper_comparison.csv", newline="") as f:
        paper = {(r["controller"], r["task"]): r["paper_top_speed_mm_s"] for r in csv.DictReader(f)}
    summary = (ROOT / "README.md").read_text(encoding="utf-8").split("## Results")[1].split("\n## ")[0]
    header, *rows = _table_rows(summary)
    controllers = [c.lower() for c in _cells(header)[1:-1]]
    assert controllers == ["standard", "fep", "fdp", "compliance", "mpc", "ppo", "ppo_robust", "ppo_adaptive"]
    for row in rows:
        task, *speeds, yong = _cells(row)
        for controller, shown in zip(controllers, speeds, strict=True):
            entry = board[controller, task.lower()]
            assert shown.split(" ")[0] == entry["top_speed_mm_s"], (task, controller)
            assert ("fails at 2" in shown) == (entry["low_speed_failure_mm_s"] == "2"), (task, controller)
        expected = " / ".join(paper.get((c, task.lower()), "") for c in ("standard", "fep", "fdp"))
        assert yong == (expected if expected.strip(" /") else "—"), task


def test_readme_example_prints_what_it_says():
    """The README's example runs as written (PyBullet, FDP on Curved) and prints the result in its comment."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    (code,) = re.findall(r"^```python\n(.*?)^```", readme, re.M | re.S)
    expected = re.search(r"# (\w+ [\d.]+ N)$", code.strip()).group(1)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().replace("rms force error ", "") == expected
