"""The type check, as a test: `mypy` with no arguments over the packages of pyproject.toml's
`[tool.mypy]`, from the repository's root. Run inside the suite, it overlaps the tests that wait
on their subprocesses instead of running alone before them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_packages_type_check() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert done.stdout.startswith("Success: no issues found"), done.stdout
