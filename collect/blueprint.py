"""The recordings' default blueprint: the viewer's three tabs (scene, ATG, wrenches) over the
entity tree of collect/entities.py, sent once per run with its first segment (docs/data.md).
"""

from __future__ import annotations

import rerun.blueprint as rrb

from collect.entities import (
    ACTION_LOG,
    ASPECT,
    ATG,
    ATG_DRAWN,
    DEPTH,
    HANDS_ORDER,
    IMAGE,
    Q_VALUES,
    TRANSITION,
    WORLD,
    WRENCH,
    WRENCH_KINDS,
)

# The 3-D default eye: behind and above the start pose, framing the orbit circle (R = 1 m about
# the cube, which starts 1 m ahead) with the robot in front.
EYE_POSITION = (-0.5, -2.1, 1.9)
EYE_TARGET = (1.0, 0.0, 0.15)

TABS = ("scene", "ATG", "wrenches")
ATG_TABS = ("graph", "weighted: width = n, colour = f")
# The wrench plots show the actions around the time cursor, so that one grasp is a readable
# spike among 40 rather than among hundreds; the selection panel widens it to the whole run.
_WRENCH_WINDOW = [
    rrb.VisibleTimeRange(
        "step",
        start=rrb.TimeRangeBoundary.cursor_relative(seq=-40),
        end=rrb.TimeRangeBoundary.cursor_relative(seq=5),
    ),
    rrb.VisibleTimeRange(
        "sim_time",
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-60.0),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=5.0),
    ),
]


def default_blueprint() -> rrb.Blueprint:
    """Three tabs (scene, ATG, wrenches), each with room at a 1600x1000 window."""
    return rrb.Blueprint(
        rrb.Tabs(_scene_tab(), _atg_tab(), _wrenches_tab(), active_tab=0),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(
            state="collapsed",
            timeline="step",
        ),
        collapse_panels=False,
    )


def _scene_tab() -> rrb.Horizontal:
    """The head camera and depth, the 3-D world, the latest transition over the action log."""
    camera = rrb.Vertical(
        _head_camera(),
        rrb.Spatial2DView(name="depth", origin=IMAGE, contents=["$origin/depth"]),
    )
    world = rrb.Spatial3DView(
        name="world",
        origin=WORLD,
        # The depth image would be drawn as a point cloud over the whole floor, hiding the robot
        # and the cube; it has its own view.
        contents=["+ $origin/**", f"- /{DEPTH}"],
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=EYE_POSITION,
            look_target=EYE_TARGET,
            eye_up=(0.0, 0.0, 1.0),
        ),
    )
    text = rrb.Vertical(
        rrb.TextDocumentView(name="transition", origin=TRANSITION),
        _action_log(),
        row_shares=[1, 3],
    )
    return rrb.Horizontal(camera, world, text, column_shares=[1.0, 1.5, 1.3], name=TABS[0])


def _atg_tab() -> rrb.Horizontal:
    """The graph (and its weighted drawing), the value image and the current aspect's edges."""
    graph = rrb.Tabs(
        pinned_graph_view(ATG_TABS[0], ATG),
        rrb.Spatial2DView(name=ATG_TABS[1], origin=ATG_DRAWN),
        active_tab=0,
        name="ATG: aspects where the robot stands around the cube (top view)",
    )
    return rrb.Horizontal(
        graph,
        rrb.Vertical(
            rrb.Spatial2DView(name="values f(s, a, s') (paper Fig. 2)", origin=Q_VALUES),
            rrb.TextDocumentView(name="current aspect: out-edges", origin=ASPECT),
            row_shares=[3, 2],
        ),
        column_shares=[1.2, 1.0],
        name=TABS[1],
    )


def pinned_graph_view(name: str, origin: str) -> rrb.GraphView:
    """A graph view of nodes logged with positions: no forces, so nothing drifts."""
    return rrb.GraphView(
        name=name,
        origin=origin,
        force_link=rrb.archetypes.ForceLink(enabled=False),
        force_many_body=rrb.archetypes.ForceManyBody(enabled=False),
        force_position=rrb.archetypes.ForcePosition(enabled=False),
        force_collision_radius=rrb.archetypes.ForceCollisionRadius(enabled=False),
        force_center=rrb.archetypes.ForceCenter(enabled=False),
    )


def _wrenches_tab() -> rrb.Horizontal:
    """A plot per hand and force or torque, beside the head camera and the action log."""
    plots = rrb.Grid(
        *[
            rrb.TimeSeriesView(
                name=f"{hand} wrist {kind} ({unit})",
                origin=f"{WRENCH}/{hand}/{kind}",
                plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True),
                time_ranges=_WRENCH_WINDOW,
            )
            for kind, _, unit in WRENCH_KINDS
            for hand in HANDS_ORDER
        ],
        grid_columns=2,
    )
    return rrb.Horizontal(
        plots,
        rrb.Vertical(_head_camera(), _action_log()),
        column_shares=[2.2, 1.0],
        name=TABS[2],
    )


def _head_camera() -> rrb.Spatial2DView:
    return rrb.Spatial2DView(
        name="head camera", origin=IMAGE, contents=["$origin/rgb", "$origin/tags"]
    )


def _action_log() -> rrb.TextLogView:
    # The step column and the body only: the entity path and level say the same on every row.
    return rrb.TextLogView(
        name="actions",
        origin=ACTION_LOG,
        columns=rrb.archetypes.TextLogColumns(
            timeline_columns=[rrb.encodings.TimelineColumn("step", visible=True)],
            text_log_columns=[
                rrb.encodings.TextLogColumn("EntityPath", visible=False),
                rrb.encodings.TextLogColumn("LogLevel", visible=False),
                rrb.encodings.TextLogColumn("Body", visible=True),
            ],
        ),
    )
