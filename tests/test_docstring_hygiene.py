"""Code, tests and benchmarks say what and why, not when: no issue numbers, cited commits or machine timings.

Measurements belong in docs/performance.md (which the code may link) and in commit bodies; the history of
a change belongs in git. Data is not prose: a hash written as a whole string literal (a trace hash, a
sha256) is not a cited commit, and a physical quantity of the model (``T = 28 ms``) is not a timing.
"""

from __future__ import annotations

import pathlib
import re

import pytest

from tests.test_docs import anchors

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The package's source folders (the five subpackages).
PACKAGE = ("envs", "baselines", "agents", "evaluation", "edgefollow")
#: Every folder whose text must not cite issues or commits.
CITING = (*PACKAGE, "tests", "benchmarks", "configs")
SUFFIXES = (".py", ".yaml", ".yml")
#: This file plants examples of what it forbids.
SELF = pathlib.Path(__file__).resolve()

#: The word the citation patterns look for, spelt apart so that this file cites none itself.
WORD = "iss" + "ue"
ISSUE = re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE)
#: A git revision: 7-40 hex digits with at least one letter and one digit, between non-alphanumerics
#: (an underscore delimits, so a test named ``..._of_<rev>`` is caught).
HEX = re.compile(r"(?<![0-9A-Za-z])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![0-9A-Za-z])")
#: A float literal with an exponent, whose mantissa digits and ``e`` look like hex (``2.2250738585072014e-308``).
FLOAT = re.compile(r"\d+\.?\d*e[-+]?\d+", re.IGNORECASE)
MICRO_TIMING = re.compile(r"\d+(\.\d+)?\s?(µs|us|ns)\b")
MACHINE_NOTE = re.compile(
    r"this (shared )?(\d-core )?machine|shared machine|machine has|machine is shared"
    r"|\b\d-core\b|\btwo-core\b|\b\d+ cores\b",
    re.IGNORECASE,
)
PERFORMANCE_LINK = re.compile(r"docs/performance\.md#([\w-]+)")


def cited_commits(line: str) -> list[str]:
    """The revisions ``line`` cites: hex tokens that are neither a whole quoted literal nor part of a float."""
    found = []
    for match in HEX.finditer(line):
        start, end = match.span()
        before, after = line[start - 1 : start], line[end : end + 1]
        if before and before in "\"'" and after == before:
            continue  # data: a hash as a whole string literal
        if any(f.start() <= start and end <= f.end() for f in FLOAT.finditer(line)):
            continue
        found.append(match.group())
    return found


def offences(line: str, timings: bool) -> list[str]:
    """What ``line`` says that it should not: issue numbers, cited commits and (if ``timings``) machine notes."""
    found = [m.group() for m in ISSUE.finditer(line)] + cited_commits(line)
    if timings:
        found += [m.group() for m in MICRO_TIMING.finditer(line)] + [m.group() for m in MACHINE_NOTE.finditer(line)]
    return found


def files(folder: str) -> list[pathlib.Path]:
    paths = sorted(p for p in (ROOT / folder).rglob("*") if p.suffix in SUFFIXES and p.is_file())
    return [p for p in paths if "__pycache__" not in p.parts and p.resolve() != SELF]


def report(folder: str, timings: bool) -> list[str]:
    return [
        f"{path.relative_to(ROOT)}:{number}: {found!r}"
        for path in files(folder)
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
        for found in offences(line, timings)
    ]


@pytest.mark.parametrize("folder", CITING)
def test_no_issue_numbers_or_cited_commits(folder: str) -> None:
    assert files(folder), f"{folder}: no source files found"
    assert report(folder, timings=False) == []


@pytest.mark.parametrize("folder", PACKAGE)
def test_no_micro_timings_or_machine_notes_in_the_package(folder: str) -> None:
    assert report(folder, timings=True) == []


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        (f'"""Fidelity to the paper ({WORD} 4)."""', [f"{WORD} 4"]),
        (f"# the Newton step before {WORD.title()} #18", [f"{WORD.title()} #18"]),
        (f"({WORD}s 17 and 19)", [f"{WORD}s 17"]),
        ("recorded at 5abb129, before the kernel", ["5abb129"]),
        ("def test_kernel_reproduces_the_traces_of_5abb129(key):", ["5abb129"]),
        ("python benchmarks/compare_traces.py 5f6802f", ["5f6802f"]),
        ("Since 4fddee2 the rate fell", ["4fddee2"]),
        ("a full sha 5abb129ba5e9de856ed83f17229ca960581ef187", ["5abb129ba5e9de856ed83f17229ca960581ef187"]),
        ('    "Straight/fdp/path/model/0.02": "0f3c9a1b2c3d4e5f",', []),  # a trace hash: data
        ("    'c197edbd76db821cef476db0482451f0e7e4115a722a95cc63e56f1df96e0ac5',", []),  # a sha256 literal
        ('  "git_commit": "5abb129ba5e9de856ed83f17229ca960581ef187",', []),  # provenance data
        ("_DBL_MIN = 2.2250738585072014e-308", []),  # a float literal
        ("digest.hexdigest()[:16]  # sha256 of the job", []),
        ("0xdeadbeef1 is a mask", []),
        ("an issue with the solver; see 12 issues", []),
    ],
)
def test_citation_patterns(line: str, expected: list[str]) -> None:
    assert offences(line, timings=False) == expected


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("# a one-row array in 0.15 us where a record scalar costs 1.1 us", ["0.15 us", "1.1 us"]),
        ("SB3 spends ~100-300 µs per call", ["300 µs"]),
        ("# 40 ns a load", ["40 ns"]),
        ("On this shared 2-core machine, under load", ["this shared 2-core machine"]),
        ("a 2-core box", ["2-core"]),
        ("(the machine has 2 cores)", ["machine has", "2 cores"]),
        ("period: float = CONTROL_PERIOD_S  # s, control period T (Yong: 28 ms)", []),
        ("#: 50 periods at 100 mm/s (T = 28 ms) look 140 mm ahead", []),
        ("# the loop's status", []),
    ],
)
def test_timing_patterns(line: str, expected: list[str]) -> None:
    assert offences(line, timings=True) == expected


def test_a_planted_citation_fails_with_its_file_and_line(tmp_path: pathlib.Path, monkeypatch) -> None:
    folder = tmp_path / "envs"
    folder.mkdir()
    (folder / "planted.py").write_text(f'"""Fine."""\n\n# as measured in {WORD} 31 at 0b46f96\n')
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    assert report("envs", timings=False) == [
        "envs/planted.py:3: " + repr(f"{WORD} 31"),
        "envs/planted.py:3: " + repr("0b46f96"),
    ]


def test_the_package_links_only_existing_performance_sections() -> None:
    headings = anchors(ROOT / "docs" / "performance.md")
    cited = {
        (str(path.relative_to(ROOT)), anchor)
        for folder in PACKAGE
        for path in files(folder)
        for anchor in PERFORMANCE_LINK.findall(path.read_text(encoding="utf-8"))
    }
    assert cited, "expected the package to link docs/performance.md"
    assert [c for c in cited if c[1] not in headings] == []
