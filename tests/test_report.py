"""`python -m analyze report`: the page of a real 20-action run against a real coarse truth, its
files and relative links, and the page rendered in headless Chromium (skipped without it)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from analyze.__main__ import main
from analyze.report.graph import NODE_FILL

CHROMIUM = Path("/usr/bin/chromium")
PNGS = ("atg.png", "score.png", "values.png", "action_mix.png")


@pytest.fixture(scope="module")
def report(short_orbit_run: Path, coarse_truth: Path, tmp_path_factory) -> Path:
    """The report of a copy of the shared run, in its default place RUN_DIR/report."""
    run = tmp_path_factory.mktemp("report") / short_orbit_run.name
    shutil.copytree(short_orbit_run, run)
    assert main(["report", str(run), "--truth", str(coarse_truth), "--quiet"]) == 0
    return run / "report"


def test_the_page_shows_its_pngs_and_links_the_runs_files(
    report: Path, coarse_truth: Path, capsys
) -> None:
    page = (report / "index.html").read_text()
    for name in PNGS:
        assert f'src="{name}"' in page
        with Image.open(report / name) as image:
            assert image.width > 300 and image.height > 200
    hrefs = re.findall(r'href="([^"]+)"', page)
    assert "../manifest.json" in hrefs and "../experiences/" in hrefs
    for href in hrefs:  # every link is relative and leads to a file or folder
        assert not href.startswith(("/", "file:", "http")) and (report / href).exists(), href
    # The page's score is the score command's.
    assert main(["score", str(report.parent), "--truth", str(coarse_truth), "--quiet"]) == 0
    (last,) = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| 20 |")]
    error = last.split("|")[2].strip()  # the checkpoint row of 20 actions
    assert f"model error <b>{error} rad</b>" in page
    assert (report / "score.csv").read_text().count("\n") == 2  # header, the 20-action row


def test_out_puts_the_report_elsewhere(
    short_orbit_run: Path, coarse_truth: Path, tmp_path: Path
) -> None:
    out = tmp_path / "elsewhere"
    argv = ["report", str(short_orbit_run), "--truth", str(coarse_truth), "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    assert not (short_orbit_run / "report").exists()
    hrefs = re.findall(r'href="([^"]+)"', (out / "index.html").read_text())
    assert all((out / h).exists() for h in hrefs)
    manifest = [h for h in hrefs if h.endswith("manifest.json")]
    assert [(out / h).resolve() for h in manifest] == [
        (short_orbit_run / "manifest.json").resolve()
    ]


@pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="no /usr/bin/chromium: apt-get install -y chromium (docs/results.md)",
)
def test_the_page_renders_with_the_graph(report: Path, tmp_path: Path) -> None:
    shot = tmp_path / "report.png"
    subprocess.run(
        [
            str(CHROMIUM),
            *("--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"),
            *("--window-size=1200,1600", f"--screenshot={shot}"),
            (report / "index.html").resolve().as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=180,
    )
    pixels = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert (pixels < 245).any(axis=2).mean() > 0.05  # not a blank page
    # The graph's nodes (their fill colour, which nothing else on the page uses) ...
    fill = np.array([int(NODE_FILL[False][i : i + 2], 16) for i in (1, 3, 5)])
    nodes = (np.abs(pixels - fill) <= 12).all(axis=2)
    assert nodes.sum() > 2000
    # ... and the graph around them: edges and labels, many non-white pixels.
    rows, cols = np.flatnonzero(nodes.any(axis=1)), np.flatnonzero(nodes.any(axis=0))
    region = pixels[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    assert (region < 235).any(axis=2).mean() > 0.08
