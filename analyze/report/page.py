"""`python -m analyze report RUN_DIR`: one run on one self-contained HTML page.

RUN_DIR/report/ (or `--out DIR`) gets index.html and the PNGs it shows: the learned ATG as a
graph, model error and transitions found against actions (`python -m analyze score`, also written
as score.csv and score.json beside it, against the truth of the run's action set), the value
matrix f(s, a, s') over time (the paper's Fig. 2, analyze.paper.figures), the action mix, the
learned edges as a table, and links (relative paths) to the run's tables and recordings.
"""

from __future__ import annotations

import argparse
import html
import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from analyze.paper.figures import fig_q_heatmaps
from analyze.report.graph import draw_atg
from analyze.report.plots import action_mix, score_curves
from analyze.scores.error_trace import TraceError, read_run_info
from analyze.scores.score import (
    RunScore,
    add_truth_options,
    csv_text,
    edge_name,
    json_text,
    made_edges,
    markdown,
    score_run,
)
from atglab.parts import TableError, read_table, write_bytes_atomic
from collect._atg_view import mean_text
from learn import replay, validate

PANELS = 10  # at most this many value snapshots in the Fig. 2 panel grid
# The run's tables, raw and derived (python -m transform, python -m learn replay), if present.
TABLES = (
    *("experiences", "frames", "wrenches", "poses", "features", "aspects"),
    *("atg_nodes", "atg_edges", "values", "atg"),
)


@dataclass(frozen=True)
class LearnedEdge:
    key: tuple[str, str, str]
    n: int
    mean: str  # rho's mean for people (collect._atg_view.mean_text)
    value: float  # f(s, a, s') after the last action


def learned_edges(run_dir: Path) -> list[LearnedEdge]:
    """Every edge of the run's final ATG, replayed from its experiences with its own learner."""
    info = read_run_info(run_dir)
    try:
        log = validate(read_table(run_dir, "experiences"))
    except TableError as exc:
        raise TraceError(" ".join(str(exc).split())) from exc
    model = replay(log, info.reward, info.learner).model
    return [
        LearnedEdge(key, edge.n, mean_text(key[1], edge.mu.tolist()), model.q.f[key])
        for key, edge in model.atg.edges.items()
    ]


def panel_checkpoints(checkpoints: list[int]) -> list[int]:
    """At most PANELS checkpoints, evenly spread, always the last."""
    if len(checkpoints) <= PANELS:
        return checkpoints
    step = len(checkpoints) / PANELS
    picked = [checkpoints[round((i + 1) * step) - 1] for i in range(PANELS)]
    return sorted(set(picked))


def write_report(run_dir: Path, out: Path, score: RunScore, every: int) -> Path:
    """Every file of the report into `out`; returns index.html."""
    assert score.trace is not None  # score_run keeps it
    out.mkdir(parents=True, exist_ok=True)
    actions = read_table(run_dir, "experiences").column("action").to_pylist()
    counts = made_edges(run_dir)
    title = f"learned ATG of {score.run_id} after {score.steps} actions"
    draw_atg(counts, out / "atg.png", title)
    score_curves(score, out / "score.png")
    panels = panel_checkpoints([c.actions for c in score.checkpoints])
    fig_q_heatmaps(score.trace, panels, out / "values.png", score.policy)
    action_mix(actions, every, out / "action_mix.png")
    write_bytes_atomic(out / "score.csv", csv_text([score]).encode())
    write_bytes_atomic(out / "score.json", json_text([score]).encode())
    page = render(run_dir, out, score, learned_edges(run_dir), Counter(actions))
    write_bytes_atomic(out / "index.html", page.encode())
    return out / "index.html"


# ------------------------------------------------------------------------------ HTML
STYLE = """
body { font-family: sans-serif; margin: 24px auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
td.l, th.l { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; }
code { background: #f4f4f4; padding: 0 3px; }
"""


def _table(header: list[str], rows: list[list[str]], left: int = 0) -> str:
    """An HTML table; the first `left` columns left-aligned. Cells are escaped here."""

    def cells(tag: str, values: list[str]) -> str:
        return "".join(
            f"<{tag}{' class=l' if i < left else ''}>{html.escape(v)}</{tag}>"
            for i, v in enumerate(values)
        )

    body = "".join(f"<tr>{cells('td', r)}</tr>" for r in rows)
    return f"<table><tr>{cells('th', header)}</tr>{body}</table>"


def _links(run_dir: Path, out: Path) -> list[str]:
    items = []
    names = ["manifest.json", *TABLES, "checkpoints"]
    names += sorted(p.name for p in run_dir.glob("recording-*.rrd"))
    for name in names:
        target = run_dir / name
        if target.exists():
            href = os.path.relpath(target, out) + ("/" if target.is_dir() else "")
            items.append(f'<a href="{html.escape(href)}">{html.escape(name)}</a>')
    return items


def render(
    run_dir: Path,
    out: Path,
    score: RunScore,
    edges: list[LearnedEdge],
    mix: Counter,
) -> str:
    """The page: headings, the PNGs by relative name, the score and edge tables, the links."""
    last = score.checkpoints[-1]
    head = markdown(score).splitlines()[2]  # the score's one-line description of the run
    checkpoints = [
        [str(c.actions), f"{c.model_error:.3f}", f"{c.orbit_found} of {score.truth_orbit_edges}"]
        + [f"{c.found} of {score.truth_edges}"]
        for c in score.checkpoints
    ]
    edge_rows = [
        [e.key[0], e.key[1], e.key[2], str(e.n), e.mean, f"{e.value:.3g}"]
        + ["yes" if e.key not in score.unknown else "no"]
        for e in edges
    ]
    columns = ["actions", "model error (rad)", "ORBIT edges found", "transitions found"]
    lift, faces = score.lift, ""
    if lift is not None:  # the lift truth: completeness over its common transitions, per face
        heavy = f"of mass >= {100 * lift.mass_min:g} % found"
        columns.append(heavy)
        for row, n in zip(checkpoints, lift.heavy_found, strict=True):
            row.append(f"{n} of {lift.heavy_edges}")
        face_rows = [
            [face, str(n), f"{lift.face_orbit_error[face]:.3f}"]
            for face, n in lift.face_orbit_edges.items()
        ]
        faces = "<p>ORBIT model error per resting face, at the end:</p>" + _table(
            ["face on top", "ORBIT edges", "model error (rad)"], face_rows, 1
        )
    for row, c in zip(checkpoints, score.checkpoints, strict=True):
        row.append(str(c.learned))
    score_table = _table([*columns, "learned edges"], checkpoints)
    edge_table = _table(["s", "action", "s'", "n", "mean rho", "f", "in truth"], edge_rows, 3)
    missing = "".join(f"<li><code>{html.escape(edge_name(e))}</code></li>" for e in score.missing)
    links = " · ".join(_links(run_dir, out))
    rrd = html.escape(os.path.join(str(run_dir), "*.rrd"))
    mix_text = ", ".join(f"{n} {html.escape(a)}" for a, n in mix.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>atg-lab run {html.escape(score.run_id)}</title><style>{STYLE}</style></head><body>
<h1>Run {html.escape(score.run_id)}</h1>
<p>{html.escape(head)}</p>
<p>After {last.actions} actions: model error <b>{last.model_error:.3f} rad</b>,
<b>{last.found} of {score.truth_edges}</b> true transitions found.</p>
<h2>Learned ATG</h2>
<img id="atg" src="atg.png" alt="the learned ATG as a graph" width="1045" height="1045">
<h2>Model error and transitions found</h2>
<img src="score.png" alt="model error and transitions found against actions">
{score_table}
{faces}
<p>Missing transitions ({len(score.missing)} of {score.truth_edges}):</p>
<ul>{missing or "<li>none</li>"}</ul>
<h2>Values f(s, a, s') over time</h2>
<img src="values.png" alt="the value matrix after each checkpoint">
<h2>Action mix</h2>
<p>{mix_text}.</p>
<img src="action_mix.png" alt="actions of each type per window">
<h2>Learned edges</h2>
{edge_table}
<h2>Files</h2>
<p>{links} · <a href="score.csv">score.csv</a> · <a href="score.json">score.json</a></p>
<p>Scrub the recordings: <code>rerun {rrd}</code></p>
</body></html>
"""


# ------------------------------------------------------------------------ the CLI
def add_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `report` with the `python -m analyze` parser."""
    parser = subparsers.add_parser(
        "report",
        help="one run on one HTML page: its ATG, score, values and action mix",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where index.html and its PNGs go (default: RUN_DIR/report)",
    )
    add_truth_options(parser)
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    score = score_run(args.run_dir, args.truth, args.truth_root, args.every, not args.quiet)
    page = write_report(args.run_dir, args.out or args.run_dir / "report", score, args.every)
    print(f"wrote {page}")
    return 0
