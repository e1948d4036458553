"""Model spec files: the Spec data model (parameters, coordinates, bodies, surfaces, contacts,
phases, guards, resets, flips, sections, groups), parameter ranges, and where the shipped specs are.

A spec is a TOML file (docs/spec-format.md), read by modelgen.spec_reader. Every problem is
reported as one SpecError line naming the file, the key and what is wrong.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from .safe_expr import CONSTANTS, FUNCTIONS, ExpressionError, parse_expression

SPEC_DIR = Path(__file__).parent / "specs"

# names a spec may not declare: the safe reader's functions and constants
_FUNCTIONS = {**FUNCTIONS, **CONSTANTS}


class SpecError(ValueError):
    """A malformed spec: the message is one line, 'file: key: what is wrong'."""


UNBOUNDED = {"text": "(-inf, inf)", "low": None, "high": None, "low_closed": False, "high_closed": False}
_RANGE_RE = re.compile(r"^\s*([\[(])\s*([^,]+?)\s*,\s*([^,]+?)\s*([\])])\s*$")


def parse_range(text):
    """'[0, inf)', '(0, inf)', '[-pi/2, pi/2]' -> range dict; ValueError (one line) otherwise."""
    if not isinstance(text, str):
        raise ValueError(f"expected an interval string such as \"(0, inf)\", got {text!r}")
    m = _RANGE_RE.match(text)
    if not m:
        raise ValueError(f"'{text}' is not an interval: write [low, high], (low, high), [low, high) or (low, high]")
    bounds = []
    for part in (m.group(2), m.group(3)):
        if part.strip() in ("inf", "+inf", "-inf"):
            bounds.append(None)
            continue
        try:
            v = float(parse_expression(part, {}, functions={}, constants={"pi": sp.pi}))
        except (ExpressionError, TypeError) as exc:
            raise ValueError(f"interval bound '{part}' is not a number ({exc})") from None
        if not math.isfinite(v):
            raise ValueError(f"interval bound '{part}' is not finite (write inf without a sign for no bound)")
        bounds.append(v)
    lo, hi = bounds
    if m.group(2).strip() in ("inf", "+inf") or m.group(3).strip() == "-inf":
        raise ValueError(f"'{text}': write the interval as (-inf, high) or (low, inf)")
    if lo is not None and hi is not None and not lo <= hi:
        raise ValueError(f"'{text}': the low bound exceeds the high bound")
    out = {"text": text.strip(), "low": lo, "high": hi,
           "low_closed": m.group(1) == "[" and lo is not None, "high_closed": m.group(4) == "]" and hi is not None}
    if hi is None and m.group(4) == "]":
        out["infinite"] = True     # "[0, inf]": +inf itself is a value (a friction coefficient: no slip)
    return out


def in_range(value, rng):
    lo, hi = rng["low"], rng["high"]
    if math.isinf(value) and value > 0 and not rng.get("infinite"):
        return False
    if lo is not None and (value < lo or (value == lo and not rng["low_closed"])):
        return False
    if hi is not None and (value > hi or (value == hi and not rng["high_closed"])):
        return False
    return True


@dataclass
class Parameter:
    name: str
    unit: str
    dim: tuple
    default: float
    description: str
    table: str = ""
    # admissible values: {"text", "low", "high", "low_closed", "high_closed"}; None bounds are infinite
    range: dict = field(default_factory=lambda: dict(UNBOUNDED))


@dataclass
class Coordinate:
    name: str
    unit: str
    dim: tuple
    description: str = ""
    periodic: bool = False      # an angle the equations see only through sin and cos (checked at derivation)


@dataclass
class Body:
    name: str
    mass: sp.Expr
    inertia: sp.Expr
    angle: sp.Expr
    com: tuple


@dataclass
class Contact:
    name: str
    point: tuple
    normal: tuple              # unit normal into the robot: floats, or sympy expressions of parameters
    kind: str
    description: str = ""
    surface: str | None = None  # the surface the normal comes from, when one is named
    # Coulomb friction coefficient (an expression of the parameters, inf allowed): a pin contact
    # with friction gets derived slip modes (modelgen.friction); None: a no-slip pin (the thesis)
    friction: object = None
    # Poisson's coefficient of restitution of its impacts (a parameter expression; None: plastic) and
    # the approach speed below which an impact stays plastic (modelgen.impact_law, docs/friction.md)
    restitution: object = None
    bounce_threshold: object = None


@dataclass
class Surface:
    """A straight surface of the environment (a slope, an inclined wall): a point on it and its
    unit normal, both expressions of the parameters."""
    name: str
    point: tuple
    normal: tuple
    description: str = ""


@dataclass
class Phase:
    name: str
    contacts: list
    coordinates: list          # list[Coordinate] of this phase's generalized coordinates
    anchors: list              # list[Coordinate]: constant during the phase, set by resets
    embedding: dict            # base coordinate name -> expr of phase coordinates and anchors
    description: str = ""
    timeout_outcome: str = ""  # outcome when no guard fires within max_duration
    max_duration: object = None  # sympy expr of parameters (seconds)
    time_scale: object = None    # fastest time scale of the phase (sets the integration step)
    # contact name -> +1 / -1 for a contact that slides along its tangent in that direction
    # (a derived slip mode, modelgen.friction); contacts not named here stick
    sliding: dict = field(default_factory=dict)
    mode_of: str | None = None   # the spec phase this derived contact mode belongs to


@dataclass
class Guard:
    name: str
    phase: str
    expr: sp.Expr
    direction: int
    next: str | None
    reset: str | None
    outcome: str | None
    description: str = ""
    at_entry: str | None = None  # outcome when the guard is already past zero as its phase begins
    # the guard fires only where every one of these is > 0 (a conjunction; empty: always)
    enabled: list = field(default_factory=list)
    # the spec guard a derived one stands for (the release from a slip mode is a "release"):
    # sections and stops on a guard count its whole family
    family: str | None = None
    # in the phase after a bounce (modelgen.friction.bounced_phases) this guard is an impact
    # instead: {"name", "next", "reset", "description"} (the tip returns to the wall it bounced from)
    after_bounce: dict | None = None


@dataclass
class Reset:
    name: str
    kind: str
    contact: str | None = None
    flip: str | None = None
    to_phase: str | None = None
    set: dict = field(default_factory=dict)
    sliding: int = 0             # a plastic impact whose tangential impulse is on the cone's edge: +1 / -1
    # a frictional impact by Routh's rule (modelgen.impact_law): (branch, side, restitution expr or 0)
    # and the spec reset it is a copy of (whose contact frame and impulse symbols it shares)
    process: tuple | None = None
    base: str | None = None


@dataclass
class Flip:
    name: str
    coordinates: dict          # coordinate (base, phase or anchor) name -> expr
    clock: sp.Expr | None


@dataclass
class Section:
    name: str
    guard: str
    state: list
    fixed: dict
    clock_value: sp.Expr | None
    description: str = ""
    search: dict = field(default_factory=dict)  # state name -> (low, high) exprs of parameters


@dataclass
class Group:
    name: str
    expr: sp.Expr
    solves: str
    description: str = ""


@dataclass
class Spec:
    path: Path
    sha256: str
    name: str
    title: str
    thesis: str
    description: str
    parameters: list
    coordinates: list
    clock: dict | None
    prescribed: dict           # name -> (expr of clock, unit, description)
    gravity: sp.Expr | None
    bodies: list
    springs: list              # dicts: name, stiffness, rest, length, phases
    dampers: list              # dicts: name, coefficient, rate_of or velocity, phases
    forces: list               # dicts: name, generalized {coord: expr}, phases
    contacts: dict
    phases: dict
    guards: dict
    resets: dict
    flips: dict
    sections: dict
    scales: dict
    groups: list
    raw: dict
    drawing: object = None     # modelgen.drawing.Drawing of the [drawing] section, or None
    surfaces: dict = field(default_factory=dict)
    # further points that may touch surfaces (modelgen.touches): {"check", "surfaces", "points", "pairs"} or None
    touches: object = None

    @property
    def param_names(self):
        return [p.name for p in self.parameters]

    def symbol(self, name):
        return sp.Symbol(name, real=True)


def spec_path(model: str) -> Path:
    return SPEC_DIR / f"{model}.toml"


def model_names():
    return sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def load_spec(path) -> Spec:
    """The checked Spec of a spec file (modelgen.spec_reader; imported here, not at the top,
    because the reader builds this module's data classes)."""
    from .spec_reader import read_spec
    return read_spec(path)
