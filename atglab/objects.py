"""The object catalogue: which physical objects a trial can place in front of the robot.

Objects are data (atglab/objects.toml, docs/objects.md), validated on load into frozen
dataclasses, so a new object is a new table in the file, not new code. The scene builder
(collect/scene.py) turns an entry into the MuJoCo body; the manifest records the entry a run used.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from atglab.config_io import ConfigError, read_config_bytes
from atglab.errors import AtgError

CATALOGUE = Path(__file__).with_name("objects.toml")
DEFAULT_OBJECT = "ARcube"

# Face name -> outward unit normal in the object frame. The order is the order tags are built in.
FACES: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}
# A face must hold the 0.20 m tag with a white margin detectors need (about a fifth of the tag),
# and the object must fit between the robot's open hands and under its camera: 0.24-0.80 m.
MIN_EXTENT = 0.24
MAX_EXTENT = 0.80
N_TAG_IDS = 587  # AprilTag 36h11
_KEYS = {"description", "size", "mass", "friction", "tags"}


class CatalogueError(AtgError, ValueError):
    """The catalogue file, or a name asked of it, is not valid."""


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    description: str
    size: tuple[float, float, float]  # m, box extents along the object's x, y, z
    mass: float  # kg
    friction: float  # MuJoCo sliding friction coefficient
    tags: tuple[tuple[str, int], ...]  # (face, tag id), in FACES order

    @property
    def half(self) -> tuple[float, float, float]:
        return (self.size[0] / 2, self.size[1] / 2, self.size[2] / 2)

    def tag_normals(self) -> dict[int, tuple[float, float, float]]:
        """Tag id -> outward normal of the face it sits on (object frame)."""
        return {tag_id: FACES[face] for face, tag_id in self.tags}


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CatalogueError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise CatalogueError(f"{where}: must be finite, got {value!r}")
    return float(value)


def parse_entry(name: str, data: object, where: str) -> ObjectSpec:
    """One catalogue table as an ObjectSpec; every problem names the object and the field."""
    at = f"{where}: object {name!r}"
    if not isinstance(data, dict):
        raise CatalogueError(f"{at}: expected a table, got {data!r}")
    unknown = sorted(set(data) - _KEYS)
    missing = sorted(_KEYS - set(data) - {"description"})
    if unknown:
        raise CatalogueError(f"{at}: unknown field {unknown[0]!r}")
    if missing:
        raise CatalogueError(f"{at}: missing field {missing[0]!r}")
    size = data["size"]
    if not isinstance(size, list) or len(size) != 3:
        raise CatalogueError(f"{at}: size must be 3 numbers (x, y, z in m), got {size!r}")
    extents = tuple(_number(v, f"{at}: size[{i}]") for i, v in enumerate(size))
    for i, v in enumerate(extents):
        if not MIN_EXTENT <= v <= MAX_EXTENT:
            raise CatalogueError(
                f"{at}: size[{i}] must be within {MIN_EXTENT}..{MAX_EXTENT} m, got {v!r}"
            )
    mass = _number(data["mass"], f"{at}: mass")
    friction = _number(data["friction"], f"{at}: friction")
    if mass <= 0:
        raise CatalogueError(f"{at}: mass must be > 0 kg, got {mass!r}")
    if friction <= 0:
        raise CatalogueError(f"{at}: friction must be > 0, got {friction!r}")
    tags = data["tags"]
    if not isinstance(tags, dict) or not tags:
        raise CatalogueError(f"{at}: tags must be a table of face = tag id, got {tags!r}")
    seen: dict[int, str] = {}
    for face, tag_id in tags.items():
        if face not in FACES:
            raise CatalogueError(f"{at}: tags: unknown face {face!r} (faces: {', '.join(FACES)})")
        if isinstance(tag_id, bool) or not isinstance(tag_id, int) or not 0 <= tag_id < N_TAG_IDS:
            raise CatalogueError(f"{at}: tags.{face}: expected a 36h11 id 0..586, got {tag_id!r}")
        if tag_id in seen:
            raise CatalogueError(
                f"{at}: tag id {tag_id} is used twice (faces {seen[tag_id]} and {face})"
            )
        seen[tag_id] = face
    description = data.get("description", "")
    if not isinstance(description, str):
        raise CatalogueError(f"{at}: description must be text, got {description!r}")
    ordered = tuple((face, int(tags[face])) for face in FACES if face in tags)
    return ObjectSpec(name, description, extents, mass, friction, ordered)  # type: ignore[arg-type]


def parse_catalogue(text: str, where: str) -> dict[str, ObjectSpec]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CatalogueError(f"{where}: not valid TOML ({exc})") from exc
    except ValueError as exc:  # an integer past Python's 4300-digit conversion limit
        raise CatalogueError(f"{where}: not a usable catalogue ({exc})") from exc
    if not data:
        raise CatalogueError(f"{where}: no objects")
    return {name: parse_entry(name, entry, where) for name, entry in data.items()}


def load_catalogue(path: str | Path | None = None) -> dict[str, ObjectSpec]:
    """Every object of the catalogue file (default: the one shipped in the package)."""
    path = Path(path) if path is not None else CATALOGUE
    try:
        text = read_config_bytes(path, "catalogue").decode("utf-8")
    except FileNotFoundError as exc:
        raise CatalogueError(f"{path}: cannot read the catalogue ({exc.strerror})") from exc
    except ConfigError as exc:
        raise CatalogueError(str(exc)) from exc
    except UnicodeDecodeError as exc:
        raise CatalogueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    return parse_catalogue(text, str(path))


@cache
def _default_catalogue() -> dict[str, ObjectSpec]:
    return load_catalogue()


def object_names(path: Path | None = None) -> tuple[str, ...]:
    return tuple(_default_catalogue() if path is None else load_catalogue(path))


def get_object(name: str, path: str | Path | None = None) -> ObjectSpec:
    """The catalogue entry called `name`; an unknown name lists the known ones."""
    catalogue = _default_catalogue() if path is None else load_catalogue(path)
    if name not in catalogue:
        raise CatalogueError(f"unknown object {name!r}; the catalogue has: {', '.join(catalogue)}")
    return catalogue[name]
