"""docs/results/regenerate.sh names one list of steps everywhere: its usage line, its default
list, the steps it accepts and its error message, docs/results.md's usage line and table rows;
each step is a function of the script, and an unknown step is one line and exit code 2."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "results" / "regenerate.sh"
RESULTS_MD = ROOT / "docs" / "results.md"


def _steps() -> list[str]:
    (line,) = re.findall(r"^#   steps: (.+)$", SCRIPT.read_text(), re.M)
    return line.split()


def test_the_script_names_one_list_of_steps() -> None:
    text, steps = SCRIPT.read_text(), _steps()
    assert "lift" in steps and steps.index("lift") < steps.index("figures")  # figures draws them
    (default,) = re.findall(r"^    steps=\((.+)\)$", text, re.M)
    assert default.split() == steps
    (accepted,) = re.findall(r"^    ([a-z_ |]+)\) \"\$step\" ;;$", text, re.M)
    assert [s.strip() for s in accepted.split("|")] == steps
    (listed,) = re.findall(r"unknown step '\$step' \(([a-z_ ]+)\)", text)
    assert listed.split() == steps
    for step in steps:
        assert re.search(rf"^{step}\(\) \{{$", text, re.M), f"no function {step}()"


def test_results_md_documents_every_step() -> None:
    text, steps = RESULTS_MD.read_text(), _steps()
    (usage,) = re.findall(r"regenerate\.sh \[STEP\.\.\.\]\s+# ([a-z_ ]+) \(default: all\)", text)
    assert usage.split() == steps
    table = text.split("| step | command | committed copy | time here |\n", 1)[1]
    rows = re.findall(r"^\| `([a-z_]+)` \| ", table.split("\n\n", 1)[0], re.M)
    assert rows == steps


def test_an_unknown_step_is_one_line_and_exit_2() -> None:
    done = subprocess.run(
        ["bash", str(SCRIPT), "no-such-step"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == [
        f"regenerate: error: unknown step 'no-such-step' ({' '.join(_steps())})"
    ]
