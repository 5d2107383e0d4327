"""One Rerun recording per planning episode: the camera, the action log and the plan on the ATG.

OUT/recordings/episode-NNNNN.rrd on timeline `t` (actions so far): `camera`, the model's ATG as
a graph (`plan/graph`, GraphNodes + GraphEdges) and drawn with arrows (`plan/drawn`), the
current aspect, the goal aspects and the plan from the current aspect (use.planner.Planner.path)
highlighted on both, the plan as a table (`plan/steps`), the episode (`log/episode`) and the
actions with their surprises and replanning (`log/actions`). Rerun's graph edges carry no colour
or width, so the plan's edges stand out in the drawing; the graph shows its nodes. The layout
and edge geometry are the collector's (collect._atg_view); the entities are this module's own,
so a planning recording never changes a run's layout.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from atglab.parts import write_bytes_atomic
from collect import _atg_view
from collect._atg_view import AtgEdge, AtgSnapshot, EdgeDrawing, mean_text, short_label
from collect.blueprint import pinned_graph_view
from use.plan_episode import Frame, PlanResult
from use.planner import Planner, PlanStep

APPLICATION_ID = "atg-lab-plan"
CAMERA = "camera"
GRAPH = "plan/graph"
DRAWN = "plan/drawn"
PATH = f"{DRAWN}/path"  # the plan's edges, over the model's
STEPS = "plan/steps"
EPISODE_LOG = "log/episode"
ACTION_LOG = "log/actions"

_CURRENT = [255, 200, 0]
_GOAL = [60, 200, 90]
_ON_PATH = [230, 80, 200]
_OTHER = [95, 115, 140]
_EDGE = [90, 90, 90]
_NEVER = timedelta(days=1)  # chunks cut by size only: the bytes depend on what was logged


@dataclass(frozen=True)
class _Graph:
    """One model's ATG for the views: its nodes, edges, their places and drawing."""

    planner: Planner
    nodes: tuple[str, ...]
    edges: dict[tuple[str, str, str], int]  # (s, a, s') -> index into snapshot's edges
    positions: dict[str, tuple[float, float]]
    drawing: EdgeDrawing

    @classmethod
    def of(cls, planner: Planner) -> _Graph:
        lib = planner.lib
        model = [e for edges in lib.out[0].values() for e in edges]
        totals: dict[tuple[str, str], int] = {}
        for e in model:
            totals[(e.aspect_from, e.action)] = totals.get((e.aspect_from, e.action), 0) + e.n
        # The value is the edge's share of its (s, a): the drawing recolours it anyway.
        edges = tuple(
            AtgEdge(
                e.aspect_from,
                e.action,
                e.aspect_to,
                e.n,
                e.mu,
                e.n / totals[(e.aspect_from, e.action)],
            )
            for e in model
        )
        snapshot = AtgSnapshot(0, lib.vocab, edges)
        index = {(e.aspect_from, e.action, e.aspect_to): i for i, e in enumerate(edges)}
        drawing = _atg_view.edge_drawing(snapshot)
        return cls(planner, snapshot.nodes, index, _atg_view.layout(snapshot.nodes), drawing)


def recording_path(out: Path, episode: int) -> Path:
    return Path(out) / "recordings" / f"episode-{episode:05d}.rrd"


def write_plan_recording(out: Path, result: PlanResult, planners: Mapping[str, Planner]) -> Path:
    """Write OUT/recordings/episode-NNNNN.rrd for an episode run with keep_frames
    (`planners`: each model's, by the name the frames carry)."""
    episode = result.episode["episode"]
    path = recording_path(out, episode)
    stream = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=f"plan-episode-{episode}",
        send_properties=False,
        batcher_config=rr.ChunkBatcherConfig(flush_tick=_NEVER),
    )
    stream.set_log_time_enabled(False)  # no wall clock in the data
    stream.set_log_tick_enabled(False)
    memory = stream.memory_recording()
    try:
        stream.send_blueprint(_blueprint(), make_active=True, make_default=True)
        _log_episode(stream, result, planners)
        stream.flush()
        data = memory.drain_as_bytes()
    finally:
        stream.disconnect()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, data)
    return path


def _blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin=CAMERA, name="head camera"),
                rrb.TextDocumentView(origin=STEPS, name="the plan"),
                row_shares=[3, 2],
            ),
            rrb.Tabs(
                rrb.Spatial2DView(origin=DRAWN, name="plan on the ATG (top view)"),
                pinned_graph_view("ATG graph", GRAPH),
                active_tab=0,
            ),
            rrb.Vertical(
                rrb.TextDocumentView(origin=EPISODE_LOG, name="episode"),
                rrb.TextLogView(origin=ACTION_LOG, name="actions"),
                row_shares=[1, 3],
            ),
            column_shares=[1.0, 1.5, 1.0],
        ),
        collapse_panels=True,
    )


def _log_episode(
    stream: rr.RecordingStream, result: PlanResult, planners: Mapping[str, Planner]
) -> None:
    e = result.episode
    stream.log(EPISODE_LOG, rr.TextDocument(_episode_text(e)), static=True)
    graphs: dict[str, _Graph] = {}
    rows = {row["t"]: row for row in result.trace}
    shown = None
    for frame in result.frames:
        stream.set_time("t", sequence=frame.t)
        row = rows.get(frame.t)  # the action that led here, then what it set off
        if row is not None:
            stream.log(ACTION_LOG, rr.TextLog(_action_text(row)))
            if row["surprised"]:
                text = f"surprise {row['belief_surprise']:.2f}: re-localising"
                stream.log(ACTION_LOG, rr.TextLog(text, level=rr.TextLogLevel.WARN))
        graph = graphs.get(frame.model)
        if graph is None:
            graph = graphs[frame.model] = _Graph.of(planners[frame.model])
        if frame.model != shown:
            _log_edges(stream, graph)
            if shown is not None:
                text = f"{frame.model}'s model plans from here"
                stream.log(ACTION_LOG, rr.TextLog(text, level=rr.TextLogLevel.WARN))
            shown = frame.model
        if e["disturbed_at"] == frame.t:
            text = f"disturbance {e['disturb']}, unseen until the next action"
            stream.log(ACTION_LOG, rr.TextLog(text, level=rr.TextLogLevel.WARN))
        if frame.rgb is not None:
            stream.log(CAMERA, rr.Image(frame.rgb).compress(jpeg_quality=80))
        _log_plan(stream, graph, frame)


def _log_edges(stream: rr.RecordingStream, graph: _Graph) -> None:
    """The model's edges, which change only with the model: in the graph and drawn in grey."""
    stream.log(
        GRAPH,
        rr.GraphEdges([(s, s2) for s, _, s2 in graph.edges], graph_type=rr.GraphType.Directed),
    )
    d = graph.drawing
    grey = np.tile(_EDGE, (len(d.arrow_radii), 1))
    stream.log(
        f"{DRAWN}/edges",
        rr.Arrows2D(origins=d.origins, vectors=d.vectors, radii=0.6 * d.arrow_radii, colors=grey),
    )
    stream.log(f"{DRAWN}/loops", rr.LineStrips2D(d.loops, radii=0.6 * d.loop_radii, colors=_EDGE))


def _log_plan(stream: rr.RecordingStream, graph: _Graph, frame: Frame) -> None:
    """The nodes coloured (current, goal, on the plan), the plan's edges and its table."""
    planner = graph.planner
    current = planner.lib.vocab[planner.lib.index(frame.aspect)]
    on_path = {s.aspect for s in frame.plan} | {s.successor for s in frame.plan}
    goals = {n for n, g in zip(planner.states, planner.goal_mask, strict=True) if g}
    looks = [
        (_CURRENT, 14.0)
        if n == current
        else (_GOAL, 12.0)
        if n in goals
        else (_ON_PATH, 12.0)
        if n in on_path
        else (_OTHER, 8.0)
        for n in graph.nodes
    ]
    colors, radii = [c for c, _ in looks], [r for _, r in looks]
    labels = [short_label(n) for n in graph.nodes]
    positions = [graph.positions[n] for n in graph.nodes]
    stream.log(
        GRAPH,
        rr.GraphNodes(
            list(graph.nodes),
            positions=positions,
            labels=labels,
            colors=colors,
            radii=radii,
            show_labels=True,
        ),
    )
    stream.log(
        f"{DRAWN}/nodes",
        rr.Points2D(
            positions, radii=radii, colors=colors, labels=labels, show_labels=True, draw_order=50.0
        ),
    )
    _log_path(stream, graph, frame.plan)
    stream.log(
        STEPS, rr.TextDocument(_steps_text(frame, planner), media_type=rr.MediaType.MARKDOWN)
    )


def _log_path(stream: rr.RecordingStream, graph: _Graph, plan: Sequence[PlanStep]) -> None:
    """The plan's edges, thick and numbered: the learned edge each step expects, else a
    straight arrow (an outcome the model never saw from there, predicted by its floor)."""
    d = graph.drawing
    arrow_of = {k: j for j, k in enumerate(d.arrow_edges)}
    loop_of = {k: j for j, k in enumerate(d.loop_edges)}
    origins, vectors, arrow_labels, loops, loop_labels = [], [], [], [], []
    for i, step in enumerate(plan):
        label = f"{i + 1}. {step.action} {mean_text(step.action, step.rho, short=True)}".strip()
        edge = graph.edges.get((step.aspect, step.action, step.successor))
        a, b = (np.asarray(graph.positions[s]) for s in (step.aspect, step.successor))
        if edge in loop_of:
            loops.append(d.loops[loop_of[edge]])
            loop_labels.append(label)
        elif edge in arrow_of:
            origins.append(d.origins[arrow_of[edge]])
            vectors.append(d.vectors[arrow_of[edge]])
            arrow_labels.append(label)
        elif step.aspect == step.successor:
            t = np.linspace(0, 2 * np.pi, 25)
            centre = a + np.array([0.0, -2 * _atg_view.NODE_RADIUS])
            loops.append(centre + _atg_view.LOOP_RADIUS * np.column_stack([np.cos(t), np.sin(t)]))
            loop_labels.append(label)
        else:
            u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
            origins.append(a + _atg_view.NODE_RADIUS * u)
            vectors.append(b - a - 2 * _atg_view.NODE_RADIUS * u)
            arrow_labels.append(label)
    stream.log(
        PATH,
        rr.Arrows2D(
            origins=np.asarray(origins).reshape(-1, 2),
            vectors=np.asarray(vectors).reshape(-1, 2),
            radii=3.0,
            colors=_ON_PATH,
            labels=arrow_labels,
            show_labels=True,
            draw_order=40.0,
        ),
    )
    stream.log(
        f"{PATH}_loops",
        rr.LineStrips2D(
            loops, radii=3.0, colors=_ON_PATH, labels=loop_labels, show_labels=True, draw_order=40.0
        ),
    )


def _episode_text(e: dict) -> str:
    outcome = "reached" if e["success"] else "not reached"
    return (
        f"{e['planner']} planner, {e['object']}, goal {e['goal']!r} ({outcome} in "
        f"{e['actions']} of {e['budget']} actions)\nworld seed {e['seed']}, disturbance "
        f"{e['disturb']}, the model's P(goal within the budget) from the first view "
        f"{e['planned_success']:.3f}\nstart {e['start_aspect']}\nfinal {e['final_aspect']}"
    )


def _action_text(row: dict) -> str:
    rho = mean_text(row["action"], row["rho"], short=True)
    p = "" if row["success_p"] is None else f", planned P {row['success_p']:.2f}"
    return (
        f"{row['t']}. {row['action']} {rho}: {short_label(row['aspect_before'])} -> "
        f"{short_label(row['aspect_after'])}{p}, surprise {row['surprise']:.2f}"
        + (", goal" if row["goal"] else "")
    )


def _steps_text(frame: Frame, planner: Planner) -> str:
    head = f"### after {frame.t} actions: at `{frame.aspect}` ({short_label(frame.aspect)})"
    if frame.aspect not in planner.states:
        head += ", which the model does not have (?)"
    goal = f"goal `{planner.goal.text}`, {frame.model}'s model"
    if not frame.plan:
        why = "the goal" if planner.goal.holds(frame.aspect) else "no plan"
        return f"{head}\n\n{goal}: {why}"
    lines = [
        head,
        "",
        f"{goal}; the plan, each step's most likely outcome:",
        "",
        "| | from | action | ρ | most likely to | P(goal) |",
        "| ---: | --- | --- | --- | --- | ---: |",
    ]
    for i, s in enumerate(frame.plan):
        lines.append(
            f"| {i + 1} | {short_label(s.aspect)} | {s.action} | {mean_text(s.action, s.rho)} "
            f"| {short_label(s.successor)} | {s.success:.3f} |"
        )
    return "\n".join(lines)
