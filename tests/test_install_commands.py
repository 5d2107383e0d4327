"""The README's two set-up commands and .ci/lock install one pinned uv: the locks are written and
installed by the same version."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_set_up_commands_and_the_lock_script_pin_one_uv() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    commands = [line for line in lines if line.startswith("    python3 -m venv .venv ")]
    assert len(commands) == 2, commands
    assert all("uv pip install --compile-bytecode -r requirements" in c for c in commands)
    pins = [pin for c in commands for pin in re.findall(r"pip install uv==(\S+)", c)]
    pins += re.findall(r"pip install --quiet uv==(\S+)", (ROOT / ".ci" / "lock").read_text())
    assert len(pins) == 3 and len(set(pins)) == 1, pins
