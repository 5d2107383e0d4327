"""What `python -m analyze score` adds for a run scored against the lift truth: the transitions of
mass >= 1 % found at each checkpoint, and the ORBIT model error per resting face at the end
(analyze.truth.lift_truth has the masses and the faces).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from analyze.scores.error_trace import EdgeKey, edge_name
from analyze.scores.model_error import model_error
from analyze.truth.lift_truth import MASS_MIN, Masses


@dataclass(frozen=True)
class LiftScore:
    mass_min: float
    heavy_edges: int  # the truth's transitions of mass >= mass_min
    heavy_found: tuple[int, ...]  # of them made, at each checkpoint
    missing_heavy: tuple[EdgeKey, ...]  # of them never made
    face_orbit_edges: dict[str, int]  # resting face -> its ORBIT edges in the truth
    face_orbit_error: dict[str, float]  # resting face -> model error over them, at the end

    def to_dict(self) -> dict:
        return {
            "mass_min": self.mass_min,
            "heavy_edges": self.heavy_edges,
            "heavy_found": list(self.heavy_found),
            "missing_heavy": [list(e) for e in self.missing_heavy],
            "face_orbit_edges": self.face_orbit_edges,
            "face_orbit_error": self.face_orbit_error,
        }


def first_found(made: Iterable[EdgeKey], wanted: set[EdgeKey]) -> list[int]:
    """After each action (`made`, the run's transitions in order): how many of `wanted` it has
    made so far."""
    seen: set[EdgeKey] = set()
    out = []
    for key in made:
        if key in wanted:
            seen.add(key)
        out.append(len(seen))
    return out


def lift_score(
    masses: Masses,
    made: Sequence[EdgeKey],
    points: Sequence[int],
    truth_orbit: Mapping[tuple[str, str], float],
    learned_orbit: Mapping[tuple[str, str], float],
) -> LiftScore:
    """The lift part of a run's score: `made` its transitions in order, `points` the
    checkpoints (action counts), `truth_orbit` the truth's ORBIT means, `learned_orbit` the
    run's at the end."""
    heavy = masses.heavy(MASS_MIN)
    counts = first_found(made, heavy)
    faces: dict[str, dict[tuple[str, str], float]] = {}
    for key, mean in truth_orbit.items():
        faces.setdefault(masses.orbit_face[key], {})[key] = mean
    return LiftScore(
        mass_min=MASS_MIN,
        heavy_edges=len(heavy),
        heavy_found=tuple(counts[min(k, len(counts)) - 1] for k in points),
        missing_heavy=tuple(sorted(heavy - set(made))),
        face_orbit_edges={f: len(edges) for f, edges in faces.items()},
        face_orbit_error={f: model_error(learned_orbit, edges) for f, edges in faces.items()},
    )


def markdown_lines(score: LiftScore, checkpoints: Sequence[int]) -> list[str]:
    """The lift part of the markdown: completeness over the heavy transitions, the face table."""
    percent = f"{100 * score.mass_min:g} %"
    lines = ["", f"Transitions of mass >= {percent} found ({score.heavy_edges} in the truth):", ""]
    lines += ["| actions | found |", "| ---: | ---: |"]
    lines += [
        f"| {k} | {n} of {score.heavy_edges} |"
        for k, n in zip(checkpoints, score.heavy_found, strict=True)
    ]
    lines += ["", "ORBIT model error per resting face, at the end:", ""]
    lines += ["| face on top | ORBIT edges | model error (rad) |", "| --- | ---: | ---: |"]
    lines += [
        f"| {f} | {score.face_orbit_edges[f]} | {score.face_orbit_error[f]:.3f} |"
        for f in score.face_orbit_edges
    ]
    lines += ["", f"Missing transitions of mass >= {percent} ({len(score.missing_heavy)}):"]
    lines += [f"- {edge_name(e)}" for e in score.missing_heavy] or ["- none"]
    return lines
