"""The repository describes the software in the present tense: no development history.

Every tracked Markdown, Python and TOML file (`git ls-files`) is one test case, so a failure
names its file and lists each offending line as file:line. What counts as history: numbered
work-session labels, "previous default" / "old default", the seeds a choice was tuned on called
by that role, a helper meaning a worker, issue numbers, and commit hashes as provenance. The one
place a commit hash belongs is docs/studies.md's "code last lived" column, which says where a
removed alternative's code can still be checked out.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()
STUDIES = "docs/studies.md"
HASH_COLUMN = "code last lived"

FORBIDDEN = {
    "a session label": re.compile(r"\bsession \d+[a-z]?\b", re.IGNORECASE),
    "numbered sessions": re.compile(r"\bsessions? \d", re.IGNORECASE),
    "'previous default'": re.compile(r"previous default", re.IGNORECASE),
    "'old default'": re.compile(r"old default", re.IGNORECASE),
    "'design seeds'": re.compile(r"\bdesign seeds?\b", re.IGNORECASE),
    "a helper (a worker)": re.compile(r"\bhelper'?s?\b", re.IGNORECASE),
    "an issue number": re.compile(r"\bissue \d+", re.IGNORECASE),
}
# 7 to 40 hex digits with at least one digit and one letter: a commit hash, not a number or a word
COMMIT = re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b", re.IGNORECASE)

# Legitimate uses, removed from a line before it is checked: (files, what, why).
ALLOWED = (
    (r".*\.py", r'scope="session"|requests\.Session', "pytest's fixture scope, a library class"),
    (r".*\.py", r"^\s*#\s*-+\s*helpers\s*$", "a section comment over helper functions"),
    (
        r".*",
        r"\b(shared|truth|simulator-truth) helpers\b|\bevery helper a test\b|\bhelper functions?\b"
        r"|\b\w+_helpers?\b|\b_helpers?\w*",
        "helper functions",
    ),
    (r"tests/test_collector\.py", r"\bhelpers\b", "a variable: the run's writer processes"),
)
_ALLOWED = tuple(
    (re.compile(files), re.compile(what, re.IGNORECASE | re.MULTILINE))
    for files, what, _why in ALLOWED
)


def _tracked() -> list[str]:
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--", "*.md", "*.py", "*.toml"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    paths = (p for p in out.decode().split("\0") if p)
    return sorted(p for p in paths if p != SELF and (ROOT / p).is_file())


TRACKED = _tracked()


def _cells(line: str) -> list[str]:
    """A Markdown table row's cells (an escaped \\| stays inside its cell)."""
    return re.split(r"(?<!\\)\|", line.strip().strip("|"))


def _hash_column(lines: list[str]) -> dict[int, int]:
    """For docs/studies.md: line index -> the index of the "code last lived" cell of its table."""
    column: dict[int, int] = {}
    current = None
    for i, line in enumerate(lines):
        if not line.lstrip().startswith("|"):
            current = None
            continue
        cells = [c.strip().lower() for c in _cells(line)]
        if current is None and HASH_COLUMN in cells:
            current = cells.index(HASH_COLUMN)
        elif current is not None:
            column[i] = current
    return column


def diary_lines(path: str, text: str) -> list[str]:
    """Every line of `text` that reads as development history, as 'path:line: what: text'."""
    allowed = [what for files, what in _ALLOWED if files.fullmatch(path)]
    lines = text.splitlines()
    hash_cells = _hash_column(lines) if path == STUDIES else {}
    hits = []
    for i, line in enumerate(lines):
        checked = line
        for what in allowed:
            checked = what.sub("", checked)
        found = [name for name, pattern in FORBIDDEN.items() if pattern.search(checked)]
        prose = checked
        if i in hash_cells:
            cells = _cells(checked)
            prose = "|".join(c for k, c in enumerate(cells) if k != hash_cells[i])
        if COMMIT.search(prose):
            found.append("a commit hash")
        if found:
            hits.append(f"{path}:{i + 1}: {', '.join(found)}: {line.strip()}")
    return hits


def test_the_scan_sees_the_tracked_files():
    assert "README.md" in TRACKED and "pyproject.toml" in TRACKED
    assert any(p.endswith(".py") for p in TRACKED) and SELF not in TRACKED


@pytest.mark.parametrize("path", TRACKED)
def test_no_development_history(path):
    hits = diary_lines(path, (ROOT / path).read_text(encoding="utf-8", errors="replace"))
    assert not hits, "development history (docs/studies.md is where it goes):\n" + "\n".join(hits)


TABLE = "| alternative | code last lived |\n| --- | --- |\n"


@pytest.mark.parametrize(
    ("path", "text", "expected"),
    [
        ("docs/x.md", "since session 12c", ["a session label, numbered sessions"]),
        ("docs/x.md", "sessions 12-12b fitted it", ["numbered sessions"]),
        ("docs/x.md", "batch 16 (previous default)", ["'previous default'"]),
        ("docs/x.md", "chosen on design seeds 20-23", ["'design seeds'"]),
        ("docs/x.md", "the helper's m10-s1-main runs", ["a helper (a worker)"]),
        ("docs/x.md", "asked by issue 13", ["an issue number"]),
        ("docs/x.md", "measured at main 8a16a0e", ["a commit hash"]),
        ("x.py", '@pytest.fixture(scope="session")', []),
        ("x.py", "    # ----------------- helpers", []),
        ("x.py", "seeds 3757552657 and 0xdeadbeef; a defaced word", []),
        (STUDIES, f"{TABLE}| greedy | adeb3a3 |", []),
        (STUDIES, f"{TABLE}| at adeb3a3 | - |", ["a commit hash"]),
        ("docs/y.md", f"{TABLE}| greedy | adeb3a3 |", ["a commit hash"]),
    ],
)
def test_the_scan_tells_history_from_legitimate_text(path, text, expected):
    found = [hit.split(": ")[1] for hit in diary_lines(path, text)]
    assert found == expected
