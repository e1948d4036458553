"""The [drawing] section of a spec: what a picture of the mechanism shows, read from the file.

Points are expressions of the coordinates and parameters (or a body's centre of mass, or a
contact's point), given once or per phase; links, springs, discs and polygons join them; walls
and grounds are the environment, placed by expressions of the parameters. modelgen turns them
into CasADi functions (`<phase>_drawing(x, p)`: the flat point coordinates of that phase, then
the points of its active contacts; `drawing_geometry(p)`: wall positions, ground heights and the
drawn sizes) and writes the structure to model.json, so that planner.figures draws any spec.

A flip of the spec is undone in pictures as a mirror about x = 0 (the frames after a flip are
drawn mirrored). That is checked at derivation (check_mirrors), not assumed: under every flip the drawn points of each
phase the flip acts on must map onto the mirror images of drawn points, and the walls onto
mirrored walls, or the spec is refused with one line.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import casadi as ca
import sympy as sp

from .spec import SpecError
from .to_casadi import SympyToCasadi

LENGTH = (0, 1, 0)
DISC_KINDS = ("mass", "joint")
WALL_SIDES = ("left", "right")
GROUND_SIDES = ("below", "above")
_KEYS = {"points", "links", "springs", "discs", "polygons", "walls", "grounds", "contacts", "trail"}
_MIRROR_SAMPLES = 3
_MIRROR_TOL = 1e-9


@dataclass
class Drawing:
    points: dict                 # name -> {phase: (X, Y)} sympy expressions
    links: list = field(default_factory=list)      # {"from", "to", "width"}
    springs: list = field(default_factory=list)    # {"from", "to", "width", "coils"}
    discs: list = field(default_factory=list)      # {"at", "radius", "kind"}
    polygons: list = field(default_factory=list)   # {"points": [names]}
    walls: list = field(default_factory=list)      # {"x", "solid"}
    grounds: list = field(default_factory=list)    # {"y", "solid"}
    contacts: list = field(default_factory=list)   # spec contact names marked (and their forces drawn)
    trail: str = ""
    mirror_flips: list = field(default_factory=list)


def _dim(dims):
    from fractions import Fraction
    return tuple(Fraction(v) for v in dims)


def read_drawing(r, raw, *, params, coords, clock, prescribed, bodies, contacts, phases, flips, scales):
    """The checked Drawing of a spec's [drawing] table (None when the spec has none).

    r: the spec reader (modelgen.toml_values.Reader), for its expression and error helpers."""
    if raw is None:
        return None
    d = r.table("drawing", raw)
    for key in d:
        if key not in _KEYS:
            r.fail(f"drawing.{key}", f"unknown key (valid: {', '.join(sorted(_KEYS))})")
    pnames = {p.name for p in params}
    own = {ph: {c.name for c in sp_ph.coordinates} | {a.name for a in sp_ph.anchors} for ph, sp_ph in phases.items()}
    everywhere = pnames | {c.name for c in coords} | set(prescribed) | ({clock["name"]} if clock else set())
    allowed = everywhere.union(*own.values()) if own else everywhere
    length = _dim(LENGTH)
    body_by_name = {b.name: b for b in bodies}

    def point_value(key, value):
        if isinstance(value, str):
            in_b, in_c = value in body_by_name, value in contacts
            if in_b and in_c:
                r.fail(key, f"'{value}' names both a body and a contact; give the point as [x, y]")
            if in_b:
                return tuple(body_by_name[value].com)
            if in_c:
                return tuple(contacts[value].point)
            r.fail(key, f"'{value}' is neither a body ({', '.join(body_by_name)}) nor a contact "
                        f"({', '.join(contacts) or 'none'}); give the point as [x, y]")
        if not isinstance(value, list) or len(value) != 2:
            r.fail(key, "expected [x, y] expressions, a body or contact name, or a table of those per phase")
        return tuple(r.expr(f"{key}[{j}]", v, allowed=allowed, unit=length) for j, v in enumerate(value))

    points = {}
    for name, value in r.table("drawing.points", d.get("points"), required=True).items():
        key = f"drawing.points.{name}"
        if not name.isidentifier():
            r.fail(key, f"'{name}' is not a valid point name")
        if isinstance(value, dict):
            missing = [ph for ph in phases if ph not in value]
            extra = [ph for ph in value if ph not in phases]
            if extra:
                r.fail(f"{key}.{extra[0]}", f"unknown phase '{extra[0]}' (valid: {', '.join(phases)})")
            if missing:
                r.fail(key, f"a point given per phase needs every phase: missing {', '.join(missing)}")
            per = {ph: point_value(f"{key}.{ph}", value[ph]) for ph in phases}
        else:
            xy = point_value(key, value)
            per = {ph: xy for ph in phases}
        for ph, xy in per.items():
            names = {s.name for e in xy for s in e.free_symbols}
            bad = sorted(names - everywhere - own[ph])
            if bad:
                r.fail(key, f"uses {', '.join(bad)}, which phase '{ph}' does not have (give the point per phase: "
                            f"{name} = {{ {ph} = [x, y], ... }})")
        points[name] = per
    if not points:
        r.fail("drawing.points", "a drawing needs at least one point")

    def ref(key, value):
        return r.ref(key, value, points, "point")

    scale = scales["length"]

    def size(key, value, default):
        if value is None:
            return default * scale
        ex = r.expr(key, value, allowed=pnames, unit=length)
        v = _at_defaults(ex, params)
        if not (v is not None and v > 0):
            r.fail(key, f"'{value}' is not positive at the parameters' defaults")
        return ex

    def items(name):
        raw_list = d.get(name, [])
        if not isinstance(raw_list, list):
            r.fail(f"drawing.{name}", f"expected an array of tables ([[drawing.{name}]])")
        return [(f"drawing.{name}[{i}]", r.table(f"drawing.{name}[{i}]", it)) for i, it in enumerate(raw_list)]

    def only(key, table, valid):
        for k in table:
            if k not in valid:
                r.fail(f"{key}.{k}", f"unknown key (valid: {', '.join(valid)})")

    dr = Drawing(points)
    for key, it in items("links"):
        only(key, it, ("from", "to", "width"))
        dr.links.append({"from": ref(key + ".from", it.get("from")), "to": ref(key + ".to", it.get("to")),
                         "width": size(key + ".width", it.get("width"), 0.08)})
    for key, it in items("springs"):
        only(key, it, ("from", "to", "width", "coils"))
        coils = it.get("coils", 6)
        if isinstance(coils, bool) or not isinstance(coils, int) or not 2 <= coils <= 50:
            r.fail(key + ".coils", f"expected a whole number of coils from 2 to 50, got {coils!r}")
        dr.springs.append({"from": ref(key + ".from", it.get("from")), "to": ref(key + ".to", it.get("to")),
                           "width": size(key + ".width", it.get("width"), 0.15), "coils": coils})
    for key, it in items("discs"):
        only(key, it, ("at", "radius", "kind"))
        kind = it.get("kind", "mass")
        if kind not in DISC_KINDS:
            r.fail(key + ".kind", f"unknown disc kind {kind!r} (valid: {', '.join(DISC_KINDS)})")
        dr.discs.append({"at": ref(key + ".at", it.get("at")), "radius": size(key + ".radius", it.get("radius"), 0.1),
                         "kind": kind})
    for key, it in items("polygons"):
        only(key, it, ("points",))
        pts = it.get("points")
        if not isinstance(pts, list) or len(pts) < 3:
            r.fail(key + ".points", "expected a list of at least three point names")
        dr.polygons.append({"points": [ref(f"{key}.points[{j}]", v) for j, v in enumerate(pts)]})
    for key, it in items("walls"):
        only(key, it, ("x", "solid"))
        solid = it.get("solid")
        if solid not in WALL_SIDES:
            r.fail(key + ".solid", f"expected the solid side of the wall, one of {', '.join(WALL_SIDES)}")
        dr.walls.append({"x": r.expr(key + ".x", it.get("x"), allowed=pnames, unit=length), "solid": solid})
    for key, it in items("grounds"):
        only(key, it, ("y", "solid"))
        solid = it.get("solid", "below")
        if solid not in GROUND_SIDES:
            r.fail(key + ".solid", f"expected the solid side of the ground, one of {', '.join(GROUND_SIDES)}")
        dr.grounds.append({"y": r.expr(key + ".y", it.get("y"), allowed=pnames, unit=length), "solid": solid})
    marked = d.get("contacts", list(contacts))
    if not isinstance(marked, list):
        r.fail("drawing.contacts", "expected a list of contact names")
    dr.contacts = [r.ref(f"drawing.contacts[{j}]", c, contacts, "contact") for j, c in enumerate(marked)]
    masses = [dsc["at"] for dsc in dr.discs if dsc["kind"] == "mass"]
    dr.trail = ref("drawing.trail", d["trail"]) if "trail" in d else (masses[0] if masses else next(iter(points)))
    dr.mirror_flips = list(flips)
    return dr


def _at_defaults(expr, params, extra=None):
    """A float value of an expression at the parameters' defaults (and `extra` symbol values)."""
    vals = {sp.Symbol(p.name, real=True): sp.Float(p.default) for p in params}
    vals.update(extra or {})
    try:
        v = complex(sp.N(expr.xreplace(vals)))
    except (TypeError, ValueError):
        return None
    return v.real if abs(v.imag) <= 1e-12 * max(1.0, abs(v.real)) and math.isfinite(v.real) else None


def check_mirrors(spec):
    """Every flip of the spec acts on its drawing as the mirror x -> -x (SpecError otherwise).

    Run after the derivation's own checks (modelgen.emit): a flip that is no symmetry of the
    equations is reported there first."""
    dr = spec.drawing
    if dr is None or not spec.flips:
        return
    params, clock, prescribed = spec.parameters, spec.clock, spec.prescribed
    contacts, phases, flips = spec.contacts, spec.phases, spec.flips

    def fail(key, msg):
        raise SpecError(f"{spec.path.name}: {key}: {msg}")
    walls = [(_at_defaults(w["x"], params), w["solid"]) for w in dr.walls]
    other = {"left": "right", "right": "left"}
    symmetric = all(x is not None for x, _ in walls) and all(
        any(abs(x + x2) <= 1e-9 * (1 + abs(x)) and s2 == other[s] for x2, s2 in walls) for x, s in walls)
    if not symmetric:
        fail("drawing.walls", f"the spec has flips ({', '.join(flips)}), which pictures undo as mirrors about "
                              "x = 0, but the walls are not symmetric about x = 0")
    presc = {sp.Symbol(k, real=True): v[0] for k, v in prescribed.items()}
    rng = random.Random(7)
    for fname, fl in flips.items():
        acted = set(fl.coordinates)
        for ph, sp_ph in phases.items():
            state = {c.name for c in sp_ph.coordinates} | {a.name for a in sp_ph.anchors}
            if sp_ph.mode_of is not None or not acted <= state:   # a derived mode: checked as its phase
                continue
            emb = {sp.Symbol(k, real=True): v for k, v in sp_ph.embedding.items()} if sp_ph.embedding else {}
            sub = {sp.Symbol(k, real=True): v for k, v in fl.coordinates.items()}
            named = [(n, per[ph]) for n, per in dr.points.items()]
            named += [(f"contact {c}", contacts[c].point) for c in dr.contacts if c in sp_ph.contacts]

            def to_phase(e):
                return e.xreplace(emb).xreplace(presc) if emb else e.xreplace(presc)
            exprs = [(n, to_phase(X), to_phase(Y)) for n, (X, Y) in named]
            if fl.clock is not None and clock:
                sub[sp.Symbol(clock["name"], real=True)] = fl.clock
            flipped = [(n, X.xreplace(sub), Y.xreplace(sub)) for n, X, Y in exprs]
            for _ in range(_MIRROR_SAMPLES):
                free = set().union(*[e.free_symbols for _n, X, Y in exprs for e in (X, Y)])
                pv = {p.name for p in params}
                vals = {s: sp.Float(rng.uniform(-0.5, 0.5)) for s in free if s.name not in pv}
                orig = [(n, _at_defaults(X, params, vals), _at_defaults(Y, params, vals)) for n, X, Y in exprs]
                flip = [(n, _at_defaults(X, params, vals), _at_defaults(Y, params, vals)) for n, X, Y in flipped]
                if any(v is None for row in orig + flip for v in row[1:]):
                    continue
                for n, fx, fy in flip:
                    if not any(abs(fx + ox) <= _MIRROR_TOL * (1 + abs(ox)) and abs(fy - oy) <= _MIRROR_TOL * (1 + abs(oy))
                               for _m, ox, oy in orig):
                        fail(f"drawing.points.{n}" if not n.startswith("contact ") else "drawing.contacts",
                               f"under flip '{fname}' in phase '{ph}' the {n if n.startswith('contact ') else 'point'} "
                               "does not land on the mirror image (x -> -x) of a drawn point, and pictures undo "
                               "flips as mirrors about x = 0")


# -- emitted functions -----------------------------------------------------------------------------
def build_drawing(builder):
    """Add `<phase>_drawing` and `drawing_geometry` to the builder's functions; the structure for
    model.json (None when the spec has no drawing)."""
    spec = builder.spec
    dr = spec.drawing
    if dr is None:
        return None
    names = list(dr.points)
    phases = {}
    for phname, ph in builder.phases.items():
        x, env = builder.phase_env(ph)
        *_unused, c, _cm = builder.phase_core(ph, env)
        vals = []
        for n in names:
            # a derived contact mode (modelgen.friction) is drawn as the spec phase it belongs to
            X, Y = dr.points[n][spec.phases[phname].mode_of or phname]
            vals += [c(X), c(Y)]
        active = [k for k in dr.contacts if k in spec.phases[phname].contacts]
        for k in active:
            vals += [c(e) for e in spec.contacts[k].point]
        builder.add(f"{phname}_drawing", [x, builder.p], ["x", "p"], [ca.vertcat(*vals)], ["points"],
                    f"drawn points of phase {phname} (x, y each: the [drawing] points in model.json's order, "
                    "then the points of the phase's marked contacts)")
        phases[phname] = {"contacts": active}
    conv = SympyToCasadi(dict(builder.penv))
    sizes = ([lk["width"] for lk in dr.links] + [s["width"] for s in dr.springs] + [dc["radius"] for dc in dr.discs])
    geo = [w["x"] for w in dr.walls] + [g["y"] for g in dr.grounds] + sizes
    out = ca.vertcat(*[conv(e) for e in geo]) if geo else ca.SX(0, 1)
    builder.add("drawing_geometry", [builder.p], ["p"], [out], ["geometry"],
                "the drawing's wall positions x, ground heights y, then its sizes (link and spring widths, disc "
                "radii) [m], in model.json's drawing order")
    k = len(dr.walls) + len(dr.grounds)
    nl, ns = len(dr.links), len(dr.springs)
    return {
        "points": names,
        "phases": phases,
        "links": [{"from": lk["from"], "to": lk["to"], "size": k + i} for i, lk in enumerate(dr.links)],
        "springs": [{"from": s["from"], "to": s["to"], "coils": s["coils"], "size": k + nl + i}
                    for i, s in enumerate(dr.springs)],
        "discs": [{"at": dc["at"], "kind": dc["kind"], "size": k + nl + ns + i} for i, dc in enumerate(dr.discs)],
        "polygons": [{"points": pg["points"]} for pg in dr.polygons],
        "walls": [{"solid": w["solid"], "index": i, "x": str(w["x"])} for i, w in enumerate(dr.walls)],
        "grounds": [{"solid": g["solid"], "index": len(dr.walls) + i, "y": str(g["y"])} for i, g in enumerate(dr.grounds)],
        "contacts": list(dr.contacts),
        "trail": dr.trail,
        "mirror_flips": list(dr.mirror_flips),
    }
