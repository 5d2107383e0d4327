"""Planning goals: an aspect, or a predicate over aspects, from one string (docs/planning.md).

A goal is one or more terms joined by ` & ` (all must hold):

    aspect=ARtag:0 ARtag:4      exactly this aspect (the tokens as perception writes them)
    tag=2                       tag 2 in view (held or not)
    held                        a valid grasp is held (the tactile feature)
    single-face                 not held, one side face's tag in view (the top's may be too)
    held-single-face            held, one side face's tag in view
    top=3                       resting with tag 3 on top (LIFT and PLACE turn the object over)

`parse_goal(text, spec)` checks every term against the object (its tag ids, its side faces) and
gives a pure predicate `Goal.holds(aspect)`; a bad goal is one line naming it (GoalError).
"""

from __future__ import annotations

from dataclasses import dataclass

from atglab.errors import AtgError
from atglab.objects import ObjectSpec
from transform import EMPTY_VISUAL, MODALITY_SEPARATOR

SIDE_FACES = ("+x", "+y", "-x", "-y")  # the faces an ORBIT turns past; +z is the top
KINDS = ("aspect", "tag", "top", "held", "single-face", "held-single-face")
VALUED = ("aspect", "tag", "top")  # the kinds written KIND=VALUE
GOAL_HELP = (
    "aspect=ASPECT, tag=N, top=N, held, single-face or held-single-face, terms joined by ' & '"
)


class GoalError(AtgError, ValueError):
    """A goal string that names no predicate over the object's aspects."""


@dataclass(frozen=True)
class Parsed:
    """An aspect's parts: the tag ids in view (in the aspect's order), whether held and whether
    lifted (held off the floor)."""

    tags: tuple[int, ...]
    held: bool
    lifted: bool = False

    @property
    def top(self) -> int | None:
        """The tag on top of a resting object: perception's order puts it last, and every view
        from the floor shows it with a side tag or two (None: held, or one tag alone)."""
        return self.tags[-1] if not self.held and len(self.tags) >= 2 else None


def parse_aspect(aspect: str) -> Parsed | None:
    """The tags and the grasp of an aspect string; None for one that is not of that form (the
    library's UNKNOWN stand-in, say)."""
    visual, _, tactile = aspect.partition(MODALITY_SEPARATOR)
    tokens = visual.split() if visual != EMPTY_VISUAL else []
    tags = []
    for token in tokens:
        kind, _, value = token.partition(":")
        if kind != "ARtag" or not value.isdigit():
            return None
        tags.append(int(value))
    touch = tactile.split()
    if touch not in ([], ["grasp"], ["grasp", "lifted"]):
        return None
    return Parsed(tuple(tags), bool(touch), "lifted" in touch)


@dataclass(frozen=True)
class Term:
    kind: str  # one of KINDS
    aspect: str = ""  # kind "aspect"
    tag: int = -1  # kinds "tag" and "top"


@dataclass(frozen=True)
class Goal:
    """A conjunction of terms over one object's aspects."""

    text: str
    terms: tuple[Term, ...]
    side_tags: frozenset[int]  # the tags on the object's side faces

    def holds(self, aspect: str) -> bool:
        parsed = parse_aspect(aspect)
        return parsed is not None and all(self._term(t, aspect, parsed) for t in self.terms)

    def _term(self, term: Term, aspect: str, parsed: Parsed) -> bool:
        sides = sum(t in self.side_tags for t in parsed.tags)
        if term.kind == "aspect":
            return aspect == term.aspect
        if term.kind == "tag":
            return term.tag in parsed.tags
        if term.kind == "top":
            return parsed.top == term.tag
        if term.kind == "held":
            return parsed.held
        if term.kind == "single-face":
            return not parsed.held and sides == 1
        return parsed.held and sides == 1  # held-single-face


def parse_goal(text: str, spec: ObjectSpec) -> Goal:
    """The goal `text` for object `spec` (module docstring); GoalError names what is wrong."""
    tags = {tag for _, tag in spec.tags}
    terms = []
    for raw in text.split("&"):
        word = raw.strip()
        name, eq, value = word.partition("=")
        name, value = name.strip(), value.strip()
        if name not in KINDS or (eq != "") != (name in VALUED):
            raise GoalError(f"goal {text!r}: {word!r} is not a term ({GOAL_HELP})")
        if name in ("tag", "top"):
            if not value.isdigit() or int(value) not in tags:
                raise GoalError(
                    f"goal {text!r}: {spec.name} has no tag {value!r} "
                    f"(its tags: {', '.join(map(str, sorted(tags)))})"
                )
            terms.append(Term(name, tag=int(value)))
        elif name == "aspect":
            parsed = parse_aspect(value)
            if not value or parsed is None:
                raise GoalError(f"goal {text!r}: {value!r} is not an aspect (e.g. ARtag:0 ARtag:4)")
            unknown = sorted(set(parsed.tags) - tags)
            if unknown:
                raise GoalError(f"goal {text!r}: {spec.name} has no tag {unknown[0]}")
            terms.append(Term("aspect", aspect=value))
        else:
            terms.append(Term(name))
    sides = frozenset(tag for face, tag in spec.tags if face in SIDE_FACES)
    return Goal(text, tuple(terms), sides)
