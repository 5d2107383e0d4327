"""What the recording shows of the ATG: node layout, labels, the edge table and the Q-value image.

Pure functions over an `AtgSnapshot` (no rerun import: collect/recording.py logs what these
return). The layout is a top view of where the robot stands around the cube: tag k sits on face
k (0 +x, 1 +y, 2 -x, 3 -y, 4 top, 5 bottom; collect/scene.py, repeated here because importing the
scene would pull in mujoco), so a visual aspect goes on a circle at the mean azimuth of the side
faces it shows, counter-clockwise as an ORBIT with theta > 0 travels. Aspects that show no top tag
sit on an inner circle, and each grasp aspect sits just outside its visual aspect (a lifted one
further out). Once a run has lifted the object (a `| grasp lifted` aspect), it may rest on any
face, and each aspect goes on the circle of the face on top, which is its last tag (the canonical
order puts the top tag last, docs/perception.md): the upright circle where it always is, the
others beside it at fixed places, one per face.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache, lru_cache

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from atglab.images import encode_drawing_png

TOP_TAG = 4
FACE_NORMAL = {
    0: (1, 0, 0),
    1: (0, 1, 0),
    2: (-1, 0, 0),
    3: (0, -1, 0),
    4: (0, 0, 1),
    5: (0, 0, -1),
}
RING_RADIUS = 300.0  # graph-view units (points at zoom 1)
INNER_RADIUS = 0.72 * RING_RADIUS  # side faces only, no top tag
GRASP_OFFSET = 0.30 * RING_RADIUS  # a grasp aspect, radially outside its visual aspect
LIFTED_OFFSET = 0.60 * RING_RADIUS  # a lifted aspect, outside its grasp aspect
RING_SPACING = 4.2 * RING_RADIUS  # between the centres of two faces' circles
# Where each face's circle is centred, in units of RING_SPACING: the upright one at the origin.
RING_CELL = {4: (0, 0), 0: (1, 0), 1: (2, 0), 2: (0, 1), 3: (1, 1), 5: (2, 1)}
NUDGE_DEG = 9.0  # two aspects that would share a place are spread along the circle by this
ACTION_ORDER = ("ORBIT", "GRASP", "RELEASE", "LIFT", "PLACE")
Q_RANGE = (0.01, 1.0)  # the colour scale of the paper's Fig. 2 (analyze/paper/figures.py), log


@dataclass(frozen=True)
class AtgEdge:
    """One (aspect_from, action, aspect_to) edge: its count, mean rho and value f(s, a, s')."""

    aspect_from: str
    action: str
    aspect_to: str
    n: int
    mu: tuple[float, ...]
    value: float


@dataclass(frozen=True)
class AtgSnapshot:
    """The ATG after `step`: aspects (with how often the robot acted from each), edges, and
    `current`, the aspect the robot is in after the step."""

    step: int
    nodes: tuple[str, ...]
    edges: tuple[AtgEdge, ...]
    visits: tuple[int, ...] = ()
    current: str | None = None

    def __post_init__(self) -> None:
        nodes = tuple(str(n) for n in self.nodes)
        if len(set(nodes)) != len(nodes):
            raise ValueError("AtgSnapshot nodes must be unique")
        visits = tuple(int(v) for v in self.visits) or (0,) * len(nodes)
        if len(visits) != len(nodes):
            raise ValueError(f"AtgSnapshot has {len(nodes)} nodes but {len(visits)} visit counts")
        known = set(nodes)
        for e in self.edges:
            if e.aspect_from not in known or e.aspect_to not in known:
                name = f"{e.aspect_from!r} -> {e.aspect_to!r}"
                raise ValueError(f"AtgSnapshot edge {name} names a node not in nodes")
        if self.current is not None and self.current not in known:
            raise ValueError(f"AtgSnapshot current aspect {self.current!r} is not in nodes")
        if self.step < -1:
            raise ValueError(f"AtgSnapshot step must be >= -1, got {self.step}")
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "edges", tuple(self.edges))
        object.__setattr__(self, "visits", visits)


@dataclass(frozen=True)
class _Parsed:
    tags: tuple[int, ...]
    grasp: bool
    lifted: bool = False


@cache  # a run has a few dozen aspects, parsed again for every edge of every step's views
def _parse(aspect: str) -> _Parsed:
    visual, _, tactile = aspect.partition("|")
    tags = []
    for token in visual.split():
        _, _, tag = token.partition(":")
        if tag.isdigit():
            tags.append(int(tag))
    return _Parsed(tuple(tags), bool(tactile.strip()), "lifted" in tactile.split())


@cache
def side_azimuths(top: int) -> dict[int, float]:
    """The azimuth (degrees) of each side face while face `top` is up, counter-clockwise about
    its normal from the lowest-numbered side face: upright, face k at 90 k degrees."""
    n = np.array(FACE_NORMAL[top])
    sides = sorted(f for f, v in FACE_NORMAL.items() if np.dot(v, n) == 0)
    ref = np.array(FACE_NORMAL[sides[0]])
    left = np.cross(n, ref)
    out = {}
    for f in sides:
        v = np.array(FACE_NORMAL[f])
        out[f] = math.degrees(math.atan2(float(v @ left), float(v @ ref))) % 360.0
    return out


def face_up(aspect: str) -> int:
    """The face on top as the aspect shows it: its last tag when it has two or more (the top tag
    sorts last), else the upright cube's top."""
    tags = _parse(aspect).tags
    return tags[-1] if len(tags) >= 2 and tags[-1] in FACE_NORMAL else TOP_TAG


def short_label(aspect: str) -> str:
    """'ARtag:3 ARtag:0 ARtag:4 | grasp' -> '3 0 4 +G', as in the Fig. 2 heatmap labels
    ('... | grasp lifted' -> '... +L')."""
    parsed = _parse(aspect)
    text = " ".join(str(t) for t in parsed.tags) if parsed.tags else aspect.split("|")[0].strip()
    lifted = aspect.endswith(" lifted")  # '| grasp lifted': held off the floor
    return (text or "-") + (" +L" if lifted else " +G" if parsed.grasp else "")


def _place(aspect: str, turned: bool = False) -> tuple[int, float | None, float]:
    """(the face on top, azimuth in degrees or None for the centre, radius) of an aspect before
    nudging; `turned`: the object may rest on any face (the run has lifted it)."""
    parsed = _parse(aspect)
    top = face_up(aspect) if turned else TOP_TAG
    azimuths = side_azimuths(top)
    sides = [azimuths[t] for t in parsed.tags if t in azimuths]
    grasp = (LIFTED_OFFSET if parsed.lifted else GRASP_OFFSET) if parsed.grasp else 0.0
    if not sides:
        return top, None, grasp  # only the top (or no) tag: the centre of the circle
    s = sum(math.sin(math.radians(a)) for a in sides)
    c = sum(math.cos(math.radians(a)) for a in sides)
    azimuth = math.degrees(math.atan2(s, c)) % 360.0
    radius = RING_RADIUS if top in parsed.tags else INNER_RADIUS
    return top, azimuth, radius + grasp


def _turned(nodes: Sequence[str]) -> bool:
    return any(_parse(n).lifted for n in nodes)


def node_order(nodes: Sequence[str]) -> list[str]:
    """Aspects around the cube: by the face on top (upright first), then azimuth, visual before
    grasp, the centre ones last."""
    nodes = list(nodes)
    turned = _turned(nodes)
    cells = list(RING_CELL)

    def key(aspect: str) -> tuple:
        top, azimuth, radius = _place(aspect, turned)
        return (cells.index(top), azimuth is None, azimuth or 0.0, radius, aspect)

    return sorted(nodes, key=key)


def layout(nodes: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Graph-view positions (y down, so counter-clockwise on screen is counter-clockwise on the
    floor seen from above); aspects that would coincide are spread along their circle."""
    return dict(_layout(tuple(nodes)))  # a copy: the cached one is shared


@cache  # the node set changes a few dozen times a run; the views ask for it every step
def _layout(nodes: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    turned = _turned(nodes)
    taken: dict[tuple[int, float | None, float], int] = {}
    out = {}
    for aspect in node_order(nodes):
        place = _place(aspect, turned)
        top, azimuth, radius = place
        k = taken.get(place, 0)
        taken[place] = k + 1
        col, row = RING_CELL[top]
        x0, y0 = col * RING_SPACING, row * RING_SPACING
        if azimuth is None:
            # The centre: spread to the right (a grasp is already offset by GRASP_OFFSET).
            out[aspect] = (x0 + radius + 0.25 * RING_RADIUS * k, y0)
            continue
        a = math.radians(azimuth + NUDGE_DEG * k)
        out[aspect] = (x0 + radius * math.cos(a), y0 - radius * math.sin(a))
    return out


def ring_label_places(nodes: Sequence[str]) -> dict[int, tuple[float, float]]:
    """Where each face's circle is named: off its upper left, beyond its lifted aspects."""
    r = 1.15 * (RING_RADIUS + LIFTED_OFFSET)
    return {
        t: (x - r * math.sqrt(0.5), y - r * math.sqrt(0.5))
        for t, (x, y) in ring_centres(nodes).items()
    }


def ring_centres(nodes: Sequence[str]) -> dict[int, tuple[float, float]]:
    """The centre of each face's circle that holds an aspect of `nodes` (the face on top)."""
    turned = _turned(nodes)
    tops = sorted({_place(n, turned)[0] for n in nodes}, key=list(RING_CELL).index)
    return {t: (RING_CELL[t][0] * RING_SPACING, RING_CELL[t][1] * RING_SPACING) for t in tops}


def mean_text(action: str, mu: Sequence[float], short: bool = False) -> str:
    """rho for people: 'θ = +0.79 rad' for ORBIT (ψ for PLACE), '(-0.086, +0.038, +0.111) m'
    for GRASP; `short` writes a GRASP point in centimetres, one decimal, for the one-line action
    log."""
    if action in ("ORBIT", "PLACE") and len(mu) == 1:
        name = "θ" if action == "ORBIT" else "ψ"
        return f"{name} {mu[0]:+.2f} rad" if short else f"{name} = {mu[0]:+.2f} rad"
    if not mu:
        return ""
    if short:
        return "(" + ", ".join(f"{100 * v:+.1f}" for v in mu) + ") cm"
    return "(" + ", ".join(f"{v:+.3f}" for v in mu) + ") m"


def edge_table(snapshot: AtgSnapshot) -> str:
    """Markdown: the current aspect and its out-edges, highest value first."""
    aspect = snapshot.current
    if aspect is None:
        return f"### step {snapshot.step}\n\nno current aspect"
    visits = dict(zip(snapshot.nodes, snapshot.visits, strict=True))[aspect]
    out = [e for e in snapshot.edges if e.aspect_from == aspect]
    out.sort(key=lambda e: (-e.value, e.action, e.aspect_to))
    lines = [
        f"### aspect `{aspect}` ({short_label(aspect)}) after step {snapshot.step}",
        "",
        f"acted from here {visits} times; {len(out)} out-edges; the graph has "
        f"{len(snapshot.nodes)} aspects and {len(snapshot.edges)} edges",
        "",
        "| action | to | n | mean ρ | f(s, a, s') |",
        "| --- | --- | ---: | --- | ---: |",
    ]
    for e in out:
        lines.append(
            f"| {e.action} | {short_label(e.aspect_to)} | {e.n} | {mean_text(e.action, e.mu)} "
            f"| {e.value:.3f} |"
        )
    return "\n".join(lines)


def q_matrix_axes(snapshot: AtgSnapshot) -> tuple[list[str], list[tuple[str, str]]]:
    """Rows (aspects s, around the cube) and columns ((a, s') of the edges so far)."""
    rows = node_order(snapshot.nodes)
    present = {(e.action, e.aspect_to) for e in snapshot.edges}
    actions = [a for a in ACTION_ORDER if any(p[0] == a for p in present)]
    actions += sorted({p[0] for p in present} - set(actions))
    cols = [(a, s2) for a in actions for s2 in rows if (a, s2) in present]
    return rows, cols


def q_matrix(snapshot: AtgSnapshot) -> tuple[list[str], list[tuple[str, str]], np.ndarray]:
    """f(s, a, s') laid out rows x cols, NaN where the edge is not (yet) in the graph."""
    rows, cols = q_matrix_axes(snapshot)
    r = {s: i for i, s in enumerate(rows)}
    c = {col: j for j, col in enumerate(cols)}
    values = np.full((len(rows), len(cols)), np.nan)
    for e in snapshot.edges:
        values[r[e.aspect_from], c[(e.action, e.aspect_to)]] = e.value
    return rows, cols, values


# --- the Q-value image -------------------------------------------------------------------------
# Drawn here with Pillow rather than logged as a bare array, so rows and columns carry their
# aspect labels; once per step, on the collector's I/O thread.

_CELL = 18  # px per matrix cell
_PAD = 8
_BACKGROUND = (24, 24, 24)
_TEXT = (225, 225, 225)
_MISSING = (62, 62, 62)  # no such edge (yet)
_CURRENT = (255, 210, 0)  # the aspect the robot is in


@cache
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


@cache
def _turbo() -> np.ndarray:
    ramp = np.arange(256, dtype=np.uint8).reshape(-1, 1)
    return cv2.applyColorMap(ramp, cv2.COLORMAP_TURBO)[:, 0, ::-1]  # BGR -> RGB, (256, 3)


def _colour(values: np.ndarray) -> np.ndarray:
    """(rows, cols, 3) uint8: turbo over log10 f in Q_RANGE, values below it at the low end."""
    lo, hi = (math.log10(v) for v in Q_RANGE)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.log10(np.clip(values, Q_RANGE[0], Q_RANGE[1])) - lo) / (hi - lo)
    index = np.nan_to_num(np.round(t * 255), nan=0).astype(np.uint8)
    rgb = _turbo()[index]
    rgb[np.isnan(values)] = _MISSING
    return rgb


@cache
def _text_width(text: str, size: int) -> int:
    left, _, right, _ = _font(size).getbbox(text)
    return int(right - left)


def q_matrix_png(snapshot: AtgSnapshot) -> bytes:
    """The value matrix of the paper's Fig. 2 after this step, labelled, as PNG bytes."""
    rows, cols, values = q_matrix(snapshot)
    row_labels = tuple(short_label(s) for s in rows)
    frame = _q_frame(row_labels, tuple(f"{a}: {short_label(s2)}" for a, s2 in cols))
    image = frame.image.copy()
    draw = ImageDraw.Draw(image)
    draw.text((_PAD, 4), f"f(s, a, s') after step {snapshot.step}", fill=_TEXT, font=_font(13))
    x0, y0 = frame.origin
    grid_w = max(1, len(cols)) * _CELL
    if cols:
        cells = np.repeat(np.repeat(_colour(values), _CELL, axis=0), _CELL, axis=1)
        # Grid lines between cells, so neighbouring equal colours stay countable (the closing
        # lines right of and below the grid are the frame's background already).
        cells[::_CELL, :] = _BACKGROUND
        cells[:, ::_CELL] = _BACKGROUND
        image.paste(Image.fromarray(cells), (x0, y0))
    if snapshot.current in rows:  # the current aspect's label in yellow, its row outlined
        i = rows.index(snapshot.current)
        label = _row_label(row_labels[i], _CURRENT)
        image.paste(label, (x0 - _PAD - label.width, y0 + i * _CELL))
        draw.rectangle(
            [(x0 - 1, y0 + i * _CELL - 1), (x0 + grid_w, y0 + (i + 1) * _CELL)],
            outline=_CURRENT,
            width=2,
        )
    # Made every step, on a core the renderer shares: atglab.images' drawing encoder takes
    # 0.7 ms for a full graph's image where OpenCV's level 1 took 3.0 ms, and writes 17% less.
    return encode_drawing_png(np.asarray(image))


@dataclass(frozen=True)
class _QFrame:
    image: Image.Image  # everything but the title, the cells and the current row's marks
    origin: tuple[int, int]  # the top-left corner of the cell grid


@lru_cache(maxsize=4)  # the axes change a few dozen times a run; text is the cost of a frame
def _q_frame(row_labels: tuple[str, ...], col_labels: tuple[str, ...]) -> _QFrame:
    label_w = max([_text_width(t, 13) for t in row_labels] + [40]) + _PAD
    header_h = max([_text_width(t, 12) for t in col_labels] + [40]) + _PAD
    title_h, legend_h = 24, 44
    grid_w, grid_h = max(1, len(col_labels)) * _CELL, max(1, len(row_labels)) * _CELL
    width = max(_PAD + label_w + grid_w + _PAD, 330)
    image = Image.new("RGB", (width, title_h + header_h + grid_h + legend_h), _BACKGROUND)
    x0, y0 = _PAD + label_w, title_h + header_h
    for i, text in enumerate(row_labels):
        label = _row_label(text, _TEXT)
        image.paste(label, (x0 - _PAD - label.width, y0 + i * _CELL))
    for j, text in enumerate(col_labels):
        image.paste(_column_label(text, header_h), (x0 + j * _CELL, title_h))
    _legend(image, ImageDraw.Draw(image), y0 + grid_h + 10, _font(12))
    return _QFrame(image, (x0, y0))


@cache
def _row_label(text: str, colour: tuple[int, int, int]) -> Image.Image:
    """A row label, right-aligned in one cell's height, drawn once per run and colour."""
    strip = Image.new("RGB", (_text_width(text, 13), _CELL), _BACKGROUND)
    ImageDraw.Draw(strip).text((0, 2), text, fill=colour, font=_font(13))
    return strip


@cache
def _column_label(text: str, height: int) -> Image.Image:
    """A column label running bottom to top, drawn once per run and label (text is the cost)."""
    strip = Image.new("RGB", (height, _CELL), _BACKGROUND)
    ImageDraw.Draw(strip).text((2, 2), text, fill=_TEXT, font=_font(12))
    return strip.rotate(90, expand=True)


def _legend(image: Image.Image, draw: ImageDraw.ImageDraw, y: int, font) -> None:
    x, w, h = _PAD + 4, 200, 10
    ramp = np.logspace(math.log10(Q_RANGE[0]), math.log10(Q_RANGE[1]), w).reshape(1, -1)
    image.paste(Image.fromarray(np.repeat(_colour(ramp), h, axis=0)), (x, y))
    lo, hi = (math.log10(v) for v in Q_RANGE)
    for v in (0.01, 0.1, 1.0):
        u = x + round((math.log10(v) - lo) / (hi - lo) * (w - 1))
        draw.line([(u, y + h), (u, y + h + 3)], fill=_TEXT)
        label = f"{v:g}"
        draw.text((u - _text_width(label, 12) // 2, y + h + 4), label, fill=_TEXT, font=font)
    draw.rectangle([(x + w + 16, y), (x + w + 26, y + h)], fill=_MISSING)
    draw.text((x + w + 32, y - 3), "no edge yet", fill=_TEXT, font=font)


# --- the weighted drawing ----------------------------------------------------------------------
# Rerun's GraphEdges carry no width or colour, so the same graph is also drawn as 2-D arrows:
# width grows with the edge's count, colour is its value on the Fig. 2 scale.

NODE_RADIUS = 16.0  # view units, where arrows start and stop
LOOP_RADIUS = 14.0
PARALLEL_GAP = 9.0  # sideways spacing of edges between the same two aspects


@dataclass(frozen=True)
class EdgeDrawing:
    """Arrows (origins, vectors) and self-loops (closed polylines), a width and colour each."""

    origins: np.ndarray  # (k, 2)
    vectors: np.ndarray  # (k, 2)
    arrow_radii: np.ndarray  # (k,)
    arrow_colors: np.ndarray  # (k, 3) uint8
    loops: list[np.ndarray]  # each (m, 2)
    loop_radii: np.ndarray
    loop_colors: np.ndarray
    # Which of the snapshot's edges each arrow and loop draws (indices into its edges).
    arrow_edges: tuple[int, ...] = ()
    loop_edges: tuple[int, ...] = ()


def edge_width(n: int) -> float:
    return 0.8 + 1.2 * math.log2(max(n, 1))


def edge_drawing(snapshot: AtgSnapshot) -> EdgeDrawing:
    keys = tuple((e.aspect_from, e.action, e.aspect_to) for e in snapshot.edges)
    geometry = _edge_geometry(snapshot.nodes, keys)
    arrows = [snapshot.edges[i] for i in geometry.arrow_edges]
    loops = [snapshot.edges[i] for i in geometry.loop_edges]

    def colours(v: list[float]) -> np.ndarray:
        return _colour(np.asarray(v, dtype=float).reshape(1, -1))[0] if v else np.zeros((0, 3))

    return EdgeDrawing(
        geometry.origins,
        geometry.vectors,
        np.asarray([edge_width(e.n) for e in arrows]),
        colours([e.value for e in arrows]),
        list(geometry.loops),
        np.asarray([edge_width(e.n) for e in loops]),
        colours([e.value for e in loops]),
        geometry.arrow_edges,
        geometry.loop_edges,
    )


@dataclass(frozen=True)
class _EdgeGeometry:
    arrow_edges: tuple[int, ...]  # indices into the snapshot's edges, in drawing order
    origins: np.ndarray
    vectors: np.ndarray
    loop_edges: tuple[int, ...]
    loops: tuple[np.ndarray, ...]


@lru_cache(maxsize=4)  # only counts and values change from step to step, the places rarely
def _edge_geometry(nodes: tuple[str, ...], keys: tuple[tuple[str, str, str], ...]) -> _EdgeGeometry:
    pos = {k: np.asarray(v) for k, v in layout(nodes).items()}
    by_pair: dict[frozenset, list[int]] = {}
    loops = []
    for i, (source, _, target) in enumerate(keys):
        if source == target:
            loops.append(i)
        else:
            by_pair.setdefault(frozenset((source, target)), []).append(i)
    arrow_edges, origins, vectors = [], [], []
    for indices in by_pair.values():
        # Edges between two aspects (either way, any action) side by side, centred on the chord.
        indices = sorted(indices, key=lambda i: (keys[i][0], keys[i][1]))
        for k, i in enumerate(indices):
            source, _, target = keys[i]
            a, b = pos[source], pos[target]
            lo, hi = sorted((source, target))
            d = (pos[hi] - pos[lo]) / max(np.linalg.norm(pos[hi] - pos[lo]), 1e-9)
            normal = np.array([-d[1], d[0]])
            shift = (k - (len(indices) - 1) / 2) * PARALLEL_GAP * normal
            u = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            start, end = a + NODE_RADIUS * u + shift, b - NODE_RADIUS * u + shift
            arrow_edges.append(i)
            origins.append(start)
            vectors.append(end - start)
    loop_lines = []
    centres = ring_centres(nodes)
    turned = _turned(nodes)
    for k, i in enumerate(loops):
        source = keys[i][0]
        p = pos[source]
        rel = p - np.asarray(centres[_place(source, turned)[0]])  # from its circle's centre
        out = rel / np.linalg.norm(rel) if np.linalg.norm(rel) > 1e-9 else np.array([0.0, -1.0])
        if not _parse(source).grasp:
            # Beside the node along the circle: outwards sits the node's grasp aspect.
            out = np.array([out[1], -out[0]])
        same = [j for j in loops[:k] if keys[j][0] == source]  # several actions
        centre = p + out * (NODE_RADIUS + LOOP_RADIUS * (1 + 1.6 * len(same)))
        t = np.linspace(0, 2 * math.pi, 25)
        r = LOOP_RADIUS * (1 + 0.6 * len(same))
        loop_lines.append(centre + r * np.column_stack([np.cos(t), np.sin(t)]))
    arrays = [np.asarray(origins).reshape(-1, 2), np.asarray(vectors).reshape(-1, 2), *loop_lines]
    for array in arrays:
        array.setflags(write=False)  # cached: every later drawing of this edge set shares them
    return _EdgeGeometry(tuple(arrow_edges), arrays[0], arrays[1], tuple(loops), tuple(arrays[2:]))
