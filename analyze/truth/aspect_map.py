"""The aspect map: the aspect seen from each viewing angle about the cube, measured on one
noise-free orbit, and the ORBIT edges and aspect regions it implies (analyze.truth.ground_truth).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from analyze.truth.observer import Observer
from analyze.truth.resting import RESTING_FACES, UPRIGHT
from atglab.angles import circular_difference, circular_mean, wrap_scalar
from atglab.objects import DEFAULT_OBJECT
from atglab.seeding import Stream, make_rng


@dataclass(frozen=True)
class AspectMap:
    """The aspect seen from each viewing angle (polar angle of the base about the cube)."""

    phi: np.ndarray  # (N,) rad, evenly spaced, phi[0] the first view
    aspects: list[str]  # (N,)

    @property
    def step(self) -> float:
        return 2.0 * math.pi / len(self.phi)


def orbit_truth(amap: AspectMap) -> dict[tuple[str, str], tuple[float, int, float]]:
    """(s, s') -> (circular mean theta, count, circular std) over the dense (start, theta) grid."""
    n = len(amap.aspects)
    thetas = np.array([wrap_scalar(j * amap.step) for j in range(n)])
    sums: dict[tuple[str, str], complex] = defaultdict(complex)
    counts: dict[tuple[str, str], int] = defaultdict(int)
    for i, s in enumerate(amap.aspects):
        for j in range(n):
            key = (s, amap.aspects[(i + j) % n])
            sums[key] += complex(math.cos(thetas[j]), math.sin(thetas[j]))
            counts[key] += 1
    out = {}
    for key in sorted(sums):
        resultant = abs(sums[key]) / counts[key]
        std = math.sqrt(-2.0 * math.log(max(resultant, 1e-12)))
        out[key] = (math.atan2(sums[key].imag, sums[key].real), counts[key], std)
    return out


def regions(amap: AspectMap) -> dict[str, tuple[float, float]]:
    """Aspect -> (angular width in degrees, circular centre in degrees) of its region."""
    out = {}
    for aspect in dict.fromkeys(amap.aspects):
        phis = amap.phi[[a == aspect for a in amap.aspects]]
        out[aspect] = (math.degrees(len(phis) * amap.step), math.degrees(circular_mean(phis)))
    return out


def aspect_map(
    seed: int, step_deg: float, progress: bool, obj: str = DEFAULT_OBJECT, face: str = UPRIGHT
) -> AspectMap:
    """Orbit a full turn in small steps, then put each grid angle's nearest view on the grid
    (the object resting on `face`, analyze.truth.resting).

    The views land a little off the commanded angles (the orbit converges within a tolerance and
    circles the perceived centre), so they are matched to the grid by their measured angle.
    """
    observer = Observer(seed, obj, face=face)
    observer.act("ORBIT", (0.0,))  # onto the circle, facing the cube
    phis, aspects = [], []
    start = observer.phi()
    travelled = 0.0
    # Counted in whole degrees of the turn (the orbits move a little more or less than asked).
    desc = "aspect map" if face == UPRIGHT else f"aspect map {face} up"
    bar = tqdm(total=360, desc=desc, disable=not progress, unit="deg")
    while travelled < 2 * math.pi + math.radians(step_deg):
        phi = observer.phi()
        phis.append(phi)
        aspects.append(observer.aspect)
        observer.act("ORBIT", (math.radians(step_deg),))
        travelled += wrap_scalar(observer.phi() - phi)
        bar.update(min(360, int(math.degrees(travelled))) - bar.n)
    bar.close()
    observer.close()
    n = int(round(360.0 / step_deg))
    grid = np.array([wrap_scalar(start + k * 2 * math.pi / n) for k in range(n)])
    seen = np.array(phis)
    nearest = [int(np.argmin(np.abs(circular_difference(seen, g)))) for g in grid]
    return AspectMap(grid, [aspects[i] for i in nearest])


def validate_orbits(
    amap: AspectMap,
    seed: int,
    samples: int,
    progress: bool,
    obj: str = DEFAULT_OBJECT,
    face: str = UPRIGHT,
) -> float:
    """Execute seeded (start, theta) pairs for real; the fraction whose outcome the map predicts.
    Each resting face draws its own pairs (the upright face the stream itself)."""
    observer = Observer(seed, obj, face=face)
    k = RESTING_FACES.index(face)
    rng = make_rng(seed, Stream.GROUND_TRUTH, *((k,) if k else ()))
    observer.execute("ORBIT", (0.0,))
    agree = 0
    for _ in tqdm(range(samples), desc="validate", disable=not progress, unit="orbit"):
        theta = float(rng.uniform(-math.pi, math.pi))
        phi = observer.phi() + theta
        seen = observer.act("ORBIT", (theta,)).aspect
        index = int(round(wrap_scalar(phi - amap.phi[0]) / amap.step)) % len(amap.aspects)
        agree += seen == amap.aspects[index]
    observer.close()
    return agree / samples
