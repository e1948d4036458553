"""Other points that may touch the environment (issue 16 item 3; thesis Sec 7.1.1).

The thesis assumes that only the DSAC's distal tip ever touches a wall. A spec's `[touches]`
table lists further points (a `[drawing]` point, a body's centre of mass or `[x, y]`) and the
`[surfaces]` they may touch; modelgen derives each point's gap to each surface (the signed
distance, positive on the side the surface's normal points to) and, in every phase (derived
contact modes included), a guard `<point>_touches_<surface>_in_<phase>` where that gap falls
through zero (model.json `touches` groups them per point and surface; they are no guard family:
no section or stop counts them).

Whether touching ends the run is a named reading, the parameter `check` names (range [0, 1]):
0 (its default) is the thesis's "only the tip touches": the guards never fire (their enabling
condition check - 1/2 > 0 fails) and every number is the thesis's; 1 ends the run with the
outcome `<point>_touched_<surface>` (also at a phase's first instant when the point already lies
beyond the surface). Either way the simulator reports each point's smallest gap over the run
from the same guards (planner.sim.touches).

```toml
[surfaces.far_wall]
point = ["d_wall", "0"]
normal = [-1, 0]

[touches]
check = "touch_check"                 # a parameter, range "[0, 1]", default 0
surfaces = ["takeoff_wall", "far_wall"]
points = { hinge = "hinge", body = "body" }
```
"""
from __future__ import annotations

import sympy as sp

from .spec import Guard, SpecError

_KEYS = {"check", "surfaces", "points", "description"}
LENGTH = (0, 1, 0)


def family_name(point, surface):
    return f"{point}_touches_{surface}"


def outcome_name(point, surface):
    return f"{point}_touched_{surface}"


def _exact(v):
    """A float normal component as an exact number where it is one (1.0 -> 1), so gaps read cleanly."""
    if isinstance(v, float):
        return sp.nsimplify(v) if float(sp.nsimplify(v)) == v else sp.Float(v)
    return v


def read_touches(r, raw, spec):
    """The checked `[touches]` table as {"check", "surfaces", "points": {name: {phase: (X, Y)}}},
    or None. r: the spec reader (its helpers name the key of every error)."""
    if raw is None:
        return None
    d = r.table("touches", raw)
    for key in d:
        if key not in _KEYS:
            r.fail(f"touches.{key}", f"unknown key (valid: {', '.join(sorted(_KEYS))})")
    params = {p.name: p for p in spec.parameters}
    check = r.ref("touches.check", d.get("check"), params, "parameter")
    rng = params[check].range
    if rng["low"] != 0 or rng["high"] != 1 or not (rng["low_closed"] and rng["high_closed"]):
        r.fail("touches.check", f"the reading's parameter '{check}' needs range \"[0, 1]\" (0: only the contacts "
                                f"touch, 1: another touch ends the run), has \"{rng['text']}\"")
    if params[check].default != 0:
        r.fail("touches.check", f"the reading's parameter '{check}' must default to 0 (the thesis's reading)")
    surfaces = d.get("surfaces")
    if not isinstance(surfaces, list) or not surfaces:
        r.fail("touches.surfaces", "expected a non-empty list of [surfaces] names")
    for j, s in enumerate(surfaces):
        r.ref(f"touches.surfaces[{j}]", s, spec.surfaces, "surface")
    if len(set(surfaces)) != len(surfaces):
        r.fail("touches.surfaces", "a surface is listed twice")
    pts = r.table("touches.points", d.get("points"), required=True)
    if not pts:
        r.fail("touches.points", "expected at least one point")
    drawn = spec.drawing.points if spec.drawing is not None else {}
    bodies = {b.name: b for b in spec.bodies}
    points = {}
    for name, value in pts.items():
        key = f"touches.points.{name}"
        if not name.isidentifier():
            r.fail(key, f"'{name}' is not a valid point name")
        if isinstance(value, str):
            if value in drawn:
                points[name] = dict(drawn[value])
            elif value in bodies:
                points[name] = {ph: tuple(bodies[value].com) for ph in spec.phases}
            else:
                r.fail(key, f"'{value}' is neither a [drawing] point ({', '.join(drawn) or 'none'}) nor a body "
                            f"({', '.join(bodies)}); give the point as [x, y]")
        elif isinstance(value, list) and len(value) == 2:
            xy = tuple(r.expr(f"{key}[{j}]", v, unit=_length()) for j, v in enumerate(value))
            points[name] = {ph: xy for ph in spec.phases}
        else:
            r.fail(key, "expected a [drawing] point or body name, or [x, y] expressions")
    return {"check": check, "surfaces": list(surfaces), "points": points,
            "description": r.text("touches.description", d.get("description"), required=False)}


def _length():
    from fractions import Fraction
    return tuple(Fraction(v) for v in LENGTH)


def gap(spec, xy, surface):
    """Signed distance of the point xy from the surface (positive on its normal's side)."""
    sf = spec.surfaces[surface]
    n = [_exact(v) for v in sf.normal]
    return sp.expand((xy[0] - sf.point[0]) * n[0] + (xy[1] - sf.point[1]) * n[1])


def expand_touches(spec, touches):
    """Add to every phase the touch guards of `touches` (read_touches); spec.touches records them."""
    spec.touches = touches
    if touches is None:
        return spec
    check = sp.Symbol(touches["check"], real=True)
    new = {}
    pairs = []
    for pname, per_phase in touches["points"].items():
        for sname in touches["surfaces"]:
            fam, out = family_name(pname, sname), outcome_name(pname, sname)
            guards = {}
            for ph, phase in spec.phases.items():
                # a derived contact mode (modelgen.friction) moves like the spec phase it belongs to
                xy = per_phase[phase.mode_of or ph]
                gname = f"{fam}_in_{ph}"
                if gname in spec.guards or gname in new:
                    raise SpecError(f"{spec.path.name}: touches: the guard name '{gname}' is taken")
                new[gname] = Guard(
                    gname, ph, gap(spec, xy, sname), -1, None, None, out,
                    f"the point {pname} touches the surface {sname} (its gap falls to 0) and {touches['check']} = 1 "
                    "makes any touch other than the contacts' the end of the run",
                    "fire", [check - sp.Rational(1, 2)])
                guards[ph] = gname
            pairs.append({"point": pname, "surface": sname, "family": fam, "outcome": out, "guards": guards})
    spec.guards.update(new)
    touches["pairs"] = pairs
    return spec
