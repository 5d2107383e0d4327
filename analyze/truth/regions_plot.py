"""The aspect regions of a ground truth's aspect map as a polar plot (aspect_regions.png)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def plot_regions(
    phi: np.ndarray,
    aspects: Sequence[str],
    widths: Mapping[str, tuple[float, float]],
    path: Path,
) -> None:
    """A polar plot of the aspect regions around the cube: the aspect seen from each viewing
    angle `phi` (rad, evenly spaced), each region labelled with its (width, centre) in degrees."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(aspects))
    colours = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    width = 2.0 * math.pi / len(phi)
    for angle, aspect in zip(phi, aspects, strict=True):
        ax.bar(
            angle,
            1.0,
            width=width,
            bottom=0.0,
            color=colours(names.index(aspect) % 10),
            edgecolor="none",
        )
    for aspect, (w, c) in widths.items():
        ax.text(
            math.radians(c), 1.18, f"{aspect}\n{w:.0f} deg", ha="center", va="center", fontsize=7
        )
    ax.set_yticks([])
    ax.set_ylim(0, 1.35)
    ax.set_title("Aspect regions: viewing angle of the robot about the cube (world frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
