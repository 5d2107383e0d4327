"""README.md's ten-minute tour, run as written in a fresh copy of the tree: the README cannot
drift from the software.

The tour's ```bash block is run line by line (comments skipped) with this interpreter as
`python`, from the copy's root, as a new user types it; then what the text after the block tells
the user to open is checked: the report page, the Rerun recordings (`rerun rrd verify`, since the
viewer needs a display) and the database in the DuckDB CLI.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEADING = "## A ten-minute tour"


def tour() -> tuple[list[str], str]:
    """The tour's commands (the first bash block of its section) and the section's text."""
    text = (ROOT / "README.md").read_text()
    start = text.index(HEADING + "\n")
    end = text.find("\n## ", start + len(HEADING))
    section = text[start : end if end != -1 else len(text)]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block, "README's tour has no ```bash block"
    commands = [line for line in block[1].splitlines() if line.strip() and not line.startswith("#")]
    return commands, section


def test_tour_commands_are_found():
    commands, section = tour()
    assert commands and all(c.startswith("python -m ") for c in commands), commands
    assert "`rerun " in section and "`duckdb " in section


def fresh_copy(dest: Path, names: list[str]) -> Path:
    """`names` (the repo_files fixture) copied under `dest`: a fresh clone of the tree."""
    for name in names:
        (dest / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, dest / name)
    return dest


@pytest.mark.slow
def test_readme_tour_runs_as_written(tmp_path, repo_files):
    commands, section = tour()
    tree = fresh_copy(tmp_path / "atg-lab", repo_files)
    bindir = str(Path(sys.executable).parent)
    env = dict(os.environ, PATH=bindir + os.pathsep + os.environ["PATH"], PYTHONPATH=str(tree))
    scores = []
    for command in commands:
        done = subprocess.run(
            command, shell=True, cwd=tree, env=env, capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        assert "Traceback" not in done.stderr, f"{command}\n{done.stderr[-2000:]}"
        if command.startswith("python -m analyze score "):
            scores.append(done.stderr)
    # The first score builds the ground truth under data/ground_truth/, the second reuses it.
    assert len(scores) == 2 and "building the ground truth of ARcube with orbit" in scores[0]
    assert "building" not in scores[1]
    truths = tree / "data" / "ground_truth"
    assert [p.name for p in truths.iterdir()] == ["ARcube-orbit"]  # no staging folder left
    summary = json.loads((truths / "ARcube-orbit" / "summary.json").read_text())
    assert summary["orbit_edges"] == 64 and summary["actions"] == ["ORBIT"]

    page = re.search(r"Open `([^`]+\.html)`", section)
    assert page and (tree / page[1]).stat().st_size > 0
    (recordings,) = re.findall(r"`rerun ([^`]+)`", section)
    files = sorted(tree.glob(recordings))
    assert files, recordings
    verify = [str(Path(bindir) / "rerun"), "rrd", "verify", *map(str, files)]
    subprocess.run(verify, cwd=tree, env=env, capture_output=True, check=True, timeout=300)
    (database,) = re.findall(r"`duckdb ([^`]+)`", section)
    count = subprocess.run(
        [str(Path(bindir) / "duckdb"), database, "-csv", "-c", "SELECT count(*) FROM experiences"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert count.stdout.split()[-1] == "400", count.stdout  # the tour's two 200-action runs
