"""`python -m analyze objects-report`: every object's ground truth side by side (docs/objects.md).

Reads each catalogue object's ground truth (analyze.truth.ground_truth.truth_dir) and writes, under
--out: `objects_aspects.png` (the aspect regions around each object, one polar plot per object),
and prints a Markdown table of aspects and transitions per object, plus the ORBIT edges the
ARcube shares with every other object and how far their true mean thetas differ.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from analyze.truth.ground_truth import DEFAULT_DIR, TruthError, read_truth, truth_dir
from atglab.angles import circular_difference
from atglab.objects import DEFAULT_OBJECT, object_names


def _aspect_map(folder: Path) -> tuple[np.ndarray, list[str]]:
    with open(folder / "aspect_map.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return np.radians([float(r["phi_deg"]) for r in rows]), [r["aspect"] for r in rows]


def _plot(maps: dict[str, tuple[np.ndarray, list[str]]], path: Path) -> None:
    import matplotlib  # lazily: it adds 0.3 s to the start of every command

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(maps)
    fig = plt.figure(figsize=(3.3 * len(names), 3.9))
    palette = plt.get_cmap("tab20")
    every = sorted({a for _, aspects in maps.values() for a in aspects})
    for i, name in enumerate(names):
        phi, aspects = maps[name]
        ax = fig.add_subplot(1, len(names), i + 1, projection="polar")
        width = 2 * math.pi / len(phi)
        for p, a in zip(phi, aspects, strict=True):
            ax.bar(p, 1.0, width=width, color=palette(every.index(a) % 20), edgecolor="none")
        ax.set_yticks([])
        ax.set_xticks([])
        ax.set_title(f"{name}\n{len(set(aspects))} visual aspects", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=palette(k % 20)) for k in range(len(every))]
    fig.legend(handles, every, loc="lower center", ncol=min(6, len(every)), fontsize=6)
    fig.suptitle("Aspect regions around each object (robot's viewing angle, world frame)")
    fig.tight_layout(rect=(0, 0.16, 1, 0.95))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def report(root: Path, out: Path, objects: list[str] | None = None) -> str:
    built = [o for o in object_names() if (truth_dir(o, root) / "summary.json").exists()]
    objects = objects or built
    if not objects:
        raise TruthError(f"{root}: no ground truth (python -m analyze ground-truth --object NAME)")
    out.mkdir(parents=True, exist_ok=True)
    truths = {o: read_truth(truth_dir(o, root)) for o in objects}
    maps = {o: _aspect_map(truth_dir(o, root)) for o in objects}
    _plot(maps, out / "objects_aspects.png")
    lines = [
        "| object | visual aspects | grasp aspects | ORBIT edges | GRASP edges | RELEASE edges "
        "| visual aspects shared with the ARcube |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    cube_visual = set(maps[DEFAULT_OBJECT][1]) if DEFAULT_OBJECT in maps else set()
    for o, truth in truths.items():
        actions = truth.edges.column("action").to_pylist()
        visual = set(maps[o][1])
        grasp = [a for a in truth.aspects if a not in visual]
        lines.append(
            f"| {o} | {len(visual)} | {len(grasp)} | {actions.count('ORBIT')} "
            f"| {actions.count('GRASP')} | {actions.count('RELEASE')} "
            f"| {len(visual & cube_visual) if cube_visual else '-'} |"
        )
    text = "\n".join(lines) + "\n"
    if DEFAULT_OBJECT in truths:
        cube = truths[DEFAULT_OBJECT].orbit
        rows = [
            "",
            "| object | ORBIT edges shared with the ARcube | mean abs. difference of true theta "
            "(deg) | max (deg) |",
            "| --- | ---: | ---: | ---: |",
        ]
        for o, truth in truths.items():
            if o == DEFAULT_OBJECT:
                continue
            shared = sorted(set(cube) & set(truth.orbit))
            if shared:
                diffs = np.degrees(
                    np.abs(
                        circular_difference(
                            np.array([cube[k] for k in shared]),
                            np.array([truth.orbit[k] for k in shared]),
                        )
                    )
                )
                rows.append(f"| {o} | {len(shared)} | {diffs.mean():.1f} | {diffs.max():.1f} |")
            else:
                rows.append(f"| {o} | 0 | - | - |")
        text += "\n".join(rows) + "\n"
    (out / "objects.md").write_text(text)
    return text


def add_command(subparsers) -> None:
    parser = subparsers.add_parser(
        "objects-report",
        help="every object's ground-truth aspects and transitions side by side",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument(
        "--root", type=Path, default=DEFAULT_DIR, help="ground-truth folder (analyze ground-truth)"
    )
    parser.add_argument(
        "--objects",
        nargs="+",
        default=None,
        help="catalogue objects to compare (default: every object with a ground truth)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("docs/img/objects"), help="folder for the figure"
    )
    parser.set_defaults(run=_run)


def _run(args) -> int:
    text = report(args.root, args.out, args.objects)  # TruthError, OSError: one line, exit 2
    print(text)
    return 0
