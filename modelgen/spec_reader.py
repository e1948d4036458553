"""Reading a spec file: TOML values turned into checked sympy objects and the Spec data model of
modelgen.spec. Nothing in a file is executed: expressions go through the safe reader
(modelgen.safe_expr), names and dimensions are checked, and every problem is one SpecError line
naming the file and the key.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import sympy as sp

from . import units as U
from .drawing import read_drawing
from .friction import expand_friction
from .massless_slip import expand_massless_slip
from .touches import expand_touches, read_touches
from .toml_values import Reader as _Reader, _d
from .spec import (UNBOUNDED, Body, Contact, Coordinate, Flip, Group, Guard, Parameter, Phase, Reset,
                   Section, Spec, SpecError, Surface, in_range, parse_range)


LENGTH = (0, 1, 0)
MASS = (1, 0, 0)
ANGLE = (0, 0, 0)
INERTIA = (1, 2, 0)


_KNOWN_TOP = {"model", "parameters", "coordinates", "clock", "prescribed", "gravity", "bodies",
              "springs", "dampers", "forces", "contacts", "phases", "guards", "resets", "flips",
              "sections", "scales", "groups", "energy", "references", "drawing", "surfaces", "touches"}


def read_spec(path) -> Spec:
    """The checked Spec of a spec file (every problem one SpecError line naming the key)."""
    path = Path(path)
    if not path.exists():
        raise SpecError(f"{path}: no such spec file")
    data = path.read_bytes()
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path.name}: not valid TOML ({str(exc).splitlines()[0]})") from None
    r = _Reader(path, raw)
    try:
        return _read_spec(path, data, raw, r)
    except SpecError:
        raise
    except (TypeError, AttributeError, KeyError, IndexError, ValueError, ZeroDivisionError) as exc:
        # a value of an unexpected type that no check above caught: still one line naming the key
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise SpecError(f"{path.name}: {r.where}: malformed value ({type(exc).__name__}"
                        f"{': ' + detail[:120] if detail else ''})") from None


def _read_spec(path, data, raw, r) -> Spec:
    for key in raw:
        if key not in _KNOWN_TOP:
            r.fail(key, f"unknown section (valid: {', '.join(sorted(_KNOWN_TOP))})")

    model = r.table("model", raw.get("model"), required=True)
    name = r.text("model.name", model.get("name"))

    # parameters
    params = []
    for pname, pd in r.table("parameters", raw.get("parameters"), required=True).items():
        key = f"parameters.{pname}"
        pd = r.table(key, pd)
        if "default" not in pd:
            r.fail(key, "parameter has no default")
        default = pd["default"]
        if isinstance(default, bool) or not isinstance(default, (int, float)) or math.isnan(default) \
                or (math.isinf(default) and not str(pd.get("range", "")).replace(" ", "").endswith("inf]")):
            r.fail(key + ".default", f"default must be a finite number (inf only with a range such as [0, inf]), "
                   f"got {default!r}")
        dim = r.unit(key + ".unit", pd.get("unit"))
        r.declare(key, pname, dim)
        rng = dict(UNBOUNDED)
        if "range" in pd:
            try:
                rng = parse_range(pd["range"])
            except ValueError as exc:
                r.fail(key + ".range", str(exc))
            if not in_range(float(default), rng):
                r.fail(key + ".default", f"default {default!r} is outside the range {rng['text']}")
        params.append(Parameter(pname, pd["unit"], dim, float(default),
                                r.text(key + ".description", pd.get("description")), pd.get("table", ""), rng))

    coords = []
    for cname, cd in r.table("coordinates", raw.get("coordinates"), required=True).items():
        key = f"coordinates.{cname}"
        cd = r.table(key, cd)
        dim = r.unit(key + ".unit", cd.get("unit"))
        r.declare(key, cname, dim)
        periodic = cd.get("periodic", False)
        if not isinstance(periodic, bool):
            r.fail(key + ".periodic", f"expected true or false, got {periodic!r}")
        if periodic and any(dim):
            r.fail(key + ".periodic", f"only an angle (unit rad) can be periodic, not a coordinate in {cd['unit']}")
        coords.append(Coordinate(cname, cd["unit"], dim, cd.get("description", ""), periodic))
    time_dim = _d((0, 0, 1))
    # velocity names of base coordinates
    for c in coords:
        r.declare(f"coordinates.{c.name}", c.name + "_dot", tuple(a - b for a, b in zip(c.dim, time_dim)))

    clock = None
    if "clock" in raw:
        cl = r.table("clock", raw["clock"])
        cname = r.text("clock.name", cl.get("name"))
        rate = r.expr("clock.rate", cl.get("rate"), unit=_d((0, 0, -1)))
        r.declare("clock.name", cname, _d(ANGLE))
        period = r.expr("clock.period", cl.get("period", "2*pi"), unit=_d(ANGLE))
        clock = {"name": cname, "rate": rate, "period": period}

    prescribed = {}
    for jname, jd in r.table("prescribed", raw.get("prescribed")).items():
        key = f"prescribed.{jname}"
        jd = r.table(key, jd)
        if clock is None:
            r.fail(key, "prescribed motion needs a [clock]")
        dim = r.unit(key + ".unit", jd.get("unit"))
        ex = r.expr(key + ".expr", jd.get("expr"), unit=dim)
        r.declare(key, jname, dim)
        prescribed[jname] = (ex, jd["unit"], jd.get("description", ""))

    gravity = None
    if "gravity" in raw:
        gd = r.table("gravity", raw["gravity"])
        gravity = r.expr("gravity.g", gd.get("g"), unit=_d((0, 1, -2)))

    bodies = []
    bnames = set()
    for i, bd in enumerate(raw.get("bodies", [])):
        key = f"bodies[{i}]"
        bd = r.table(key, bd)
        bname = r.text(key + ".name", bd.get("name"))
        if bname in bnames:
            r.fail(key + ".name", f"duplicate body '{bname}'")
        bnames.add(bname)
        com = bd.get("com")
        if not isinstance(com, list) or len(com) != 2:
            r.fail(key + ".com", "expected a list of two expressions [x, y]")
        bodies.append(Body(
            bname,
            r.expr(key + ".mass", bd.get("mass"), unit=_d(MASS)),
            r.expr(key + ".inertia", bd.get("inertia", "0"), unit=_d(INERTIA)),
            r.expr(key + ".angle", bd.get("angle", "0"), unit=_d(ANGLE)),
            tuple(r.expr(f"{key}.com[{j}]", c, unit=_d(LENGTH)) for j, c in enumerate(com)),
        ))
    if not bodies:
        r.fail("bodies", "a model needs at least one body")

    # phases: their own coordinates and anchors are declared before expressions use them
    phases_raw = r.table("phases", raw.get("phases"), required=True)
    phases = {}
    for phname, phd in phases_raw.items():
        key = f"phases.{phname}"
        phd = r.table(key, phd)
        pcoords, anchors = [], []
        for group_key, out in (("coordinates", pcoords), ("anchors", anchors)):
            for cname, cd in r.table(f"{key}.{group_key}", phd.get(group_key)).items():
                ckey = f"{key}.{group_key}.{cname}"
                cd = r.table(ckey, cd)
                dim = r.unit(ckey + ".unit", cd.get("unit"))
                if "periodic" in cd:
                    r.fail(ckey + ".periodic", "only base coordinates ([coordinates]) can be declared periodic")
                if cname in r.symbols:
                    # phases may share own coordinates (same unit); base names are reserved
                    if r.dims[cname] != dim or cname in {c.name for c in coords}:
                        r.fail(ckey, f"duplicate name '{cname}'")
                else:
                    r.declare(ckey, cname, dim)
                    if group_key == "coordinates":
                        r.declare(ckey, cname + "_dot", tuple(a - b for a, b in zip(dim, time_dim)))
                out.append(Coordinate(cname, cd["unit"], dim, cd.get("description", "")))
        pcontacts = phd.get("contacts", [])
        if not isinstance(pcontacts, list) or not all(isinstance(c, str) for c in pcontacts):
            r.fail(key + ".contacts", "expected a list of contact names")
        r.text(key + ".description", phd.get("description"), required=False)
        phases[phname] = Phase(phname, list(pcontacts), pcoords or list(coords), anchors, {},
                               phd.get("description", ""),
                               r.name(key + ".timeout_outcome", phd.get("timeout_outcome")) or f"no_event_in_{phname}")
        if "time_scale" in phd:
            phases[phname].time_scale = r.expr(key + ".time_scale", phd["time_scale"],
                                               allowed={pp.name: pp for pp in params}, unit=time_dim)
        if "max_duration" in phd:
            phases[phname].max_duration = r.expr(key + ".max_duration", phd["max_duration"],
                                                 allowed={pp.name: pp for pp in params}, unit=time_dim)
        if "coordinates" in phd and "embedding" not in phd:
            r.fail(key, "a phase with its own coordinates needs an 'embedding' of the base coordinates")
        if "embedding" in phd:
            emb = r.table(key + ".embedding", phd["embedding"])
            for c in coords:
                if c.name not in emb:
                    r.fail(key + ".embedding", f"missing base coordinate '{c.name}'")
            allowed = {n for n in r.symbols if n not in {c.name for c in coords}}
            for cname, ex in emb.items():
                if cname not in {c.name for c in coords}:
                    r.fail(f"{key}.embedding.{cname}", f"'{cname}' is not a base coordinate")
                cdim = next(c.dim for c in coords if c.name == cname)
                phases[phname].embedding[cname] = r.expr(f"{key}.embedding.{cname}", ex, allowed=allowed, unit=cdim)

    # surfaces of the environment: a point and a normal, expressions of the parameters
    surfaces = {}
    pnames = {pp.name: pp for pp in params}
    for sname, sd in r.table("surfaces", raw.get("surfaces")).items():
        key = f"surfaces.{sname}"
        sd = r.table(key, sd)
        point = sd.get("point", ["0", "0"])
        if not isinstance(point, list) or len(point) != 2:
            r.fail(key + ".point", "expected a list of two expressions [x, y]")
        surfaces[sname] = Surface(sname, tuple(r.expr(f"{key}.point[{j}]", v, allowed=pnames, unit=_d(LENGTH))
                                               for j, v in enumerate(point)),
                                  _normal(r, key + ".normal", sd.get("normal"), params),
                                  r.text(key + ".description", sd.get("description"), required=False))

    # contacts and their multipliers (thesis sign: M qdd + h = -A^T lambda)
    contacts = {}
    for cname, cd in r.table("contacts", raw.get("contacts")).items():
        key = f"contacts.{cname}"
        cd = r.table(key, cd)
        kind = cd.get("kind", "pin")
        if kind not in ("pin", "massless_leg"):
            r.fail(key + ".kind", f"unknown contact kind '{kind}' (valid: pin, massless_leg)")
        point = cd.get("point", [])
        if not isinstance(point, list) or len(point) != 2:
            r.fail(key + ".point", "expected a list of two expressions [x, y]")
        surface = None
        if "surface" in cd:
            if "normal" in cd:
                r.fail(key, "give either a normal or a surface (whose normal the contact takes), not both")
            surface = r.ref(key + ".surface", cd["surface"], surfaces, "surface")
            normal = surfaces[surface].normal
        else:
            normal = _normal(r, key + ".normal", cd.get("normal"), params)
        friction = None
        if "friction" in cd:
            if kind not in ("pin", "massless_leg"):
                r.fail(key + ".friction", "only a pin or massless_leg contact can have a friction coefficient")
            friction = r.expr(key + ".friction", cd["friction"], allowed={pp.name: pp for pp in params},
                              unit=_d((0, 0, 0)))
        restitution = bounce = None
        if "restitution" in cd:
            if friction is None:
                r.fail(key + ".restitution", "restitution needs a friction coefficient (friction = \"mu\", inf allowed)")
            restitution = r.expr(key + ".restitution", cd["restitution"], allowed={pp.name: pp for pp in params},
                                 unit=_d((0, 0, 0)))
            if "bounce_threshold" in cd:
                bounce = r.expr(key + ".bounce_threshold", cd["bounce_threshold"],
                                allowed={pp.name: pp for pp in params}, unit=_d((0, 1, -1)))
        elif "bounce_threshold" in cd:
            r.fail(key + ".bounce_threshold", "a bounce threshold needs a restitution coefficient")
        contacts[cname] = Contact(cname, tuple(r.expr(f"{key}.point[{j}]", p, unit=_d(LENGTH)) for j, p in enumerate(point)),
                                  normal, kind, cd.get("description", ""), surface, friction, restitution, bounce)
        for suffix in ("n", "t"):
            r.declare(key, f"lambda_{cname}_{suffix}", _d((1, 1, -2)))
    for phname, ph in phases.items():
        for c in ph.contacts:
            if c not in contacts:
                r.fail(f"phases.{phname}.contacts", f"unknown contact '{c}' (valid: {', '.join(contacts) or 'none'})")

    springs, dampers, forces = [], [], []
    for i, sd in enumerate(raw.get("springs", [])):
        key = f"springs[{i}]"
        sd = r.table(key, sd)
        springs.append({"name": r.text(key + ".name", sd.get("name")),
                        "stiffness": r.expr(key + ".stiffness", sd.get("stiffness"), unit=_d((1, 0, -2))),
                        "rest": r.expr(key + ".rest", sd.get("rest"), unit=_d(LENGTH)),
                        "length": r.expr(key + ".length", sd.get("length"), unit=_d(LENGTH)),
                        "phases": _phase_list(r, key, sd, phases)})
    for i, dd in enumerate(raw.get("dampers", [])):
        key = f"dampers[{i}]"
        dd = r.table(key, dd)
        # rate_of: D = c/2 (d/dt expr)^2 (a damper on a coordinate, e.g. a torque damper at a pivot);
        # velocity: D = c/2 v^2 with v an expression of the rates (a linear drag on a velocity
        # component, e.g. zeta*psi_dot, the tangential velocity of a body on a leg)
        if ("rate_of" in dd) == ("velocity" in dd):
            r.fail(key, "a damper needs exactly one of rate_of (D = c/2 (d/dt expr)^2) or velocity "
                   "(D = c/2 v^2, v linear in the coordinate rates)")
        coef = r.expr(key + ".coefficient", dd.get("coefficient"))
        cdim = r.dim_of(key + ".coefficient", coef)
        if "velocity" in dd:
            rate, vel = None, r.expr(key + ".velocity", dd.get("velocity"))
            vdim = r.dim_of(key + ".velocity", vel)
            what = f"c*({dd.get('velocity')})^2"
        else:
            rate, vel = r.expr(key + ".rate_of", dd.get("rate_of")), None
            vdim = tuple(a - b for a, b in zip(r.dim_of(key + ".rate_of", rate), time_dim))
            what = f"c*(d/dt {dd.get('rate_of')})^2"
        # the Rayleigh function must be a power: kg m^2 s^-3
        power = tuple(c + 2 * v for c, v in zip(cdim, vdim))
        if power != _d((1, 2, -3)):
            r.fail(key + ".coefficient", f"damper coefficient units {U.format_dim(cdim)} do not make {what} a power")
        dampers.append({"name": r.text(key + ".name", dd.get("name")), "coefficient": coef,
                        "rate_of": rate, "velocity": vel, "phases": _phase_list(r, key, dd, phases)})
    for i, fd in enumerate(raw.get("forces", [])):
        key = f"forces[{i}]"
        fd = r.table(key, fd)
        gen = {}
        for cname, ex in r.table(key + ".generalized", fd.get("generalized"), required=True).items():
            if cname not in r.dims or cname.endswith("_dot"):
                r.fail(f"{key}.generalized.{cname}", f"unknown coordinate '{cname}'")
            energy = _d((1, 2, -2))
            gen[cname] = r.expr(f"{key}.generalized.{cname}", ex,
                                unit=tuple(e - c for e, c in zip(energy, r.dims[cname])))
        forces.append({"name": r.text(key + ".name", fd.get("name")), "generalized": gen,
                       "phases": _phase_list(r, key, fd, phases)})

    flips = {}
    for fname, fd in r.table("flips", raw.get("flips")).items():
        key = f"flips.{fname}"
        fd = r.table(key, fd)
        fc = {}
        for cname, ex in r.table(key + ".coordinates", fd.get("coordinates"), required=True).items():
            if cname not in r.dims or cname.endswith("_dot"):
                r.fail(f"{key}.coordinates.{cname}", f"unknown coordinate '{cname}'")
            fc[cname] = r.expr(f"{key}.coordinates.{cname}", ex, unit=r.dims[cname])
        ck = r.expr(key + ".clock", fd["clock"], unit=_d(ANGLE)) if "clock" in fd else None
        flips[fname] = Flip(fname, fc, ck)

    resets = {}
    for rname, rd in r.table("resets", raw.get("resets")).items():
        key = f"resets.{rname}"
        rd = r.table(key, rd)
        kind = rd.get("kind")
        if not isinstance(kind, str) or kind not in ("identity", "plastic_impact", "coordinate_change"):
            r.fail(key + ".kind", f"unknown reset kind '{kind}' (valid: identity, plastic_impact, coordinate_change)")
        rs = Reset(rname, kind)
        if kind == "plastic_impact":
            rs.contact = r.ref(key + ".contact", rd.get("contact"), contacts, "contact")
        flip = rd.get("then_flip", rd.get("flip"))
        if flip is not None and (not isinstance(flip, str) or flip not in flips):
            r.fail(key + ".flip", f"unknown flip '{flip}'")
        rs.flip = flip
        if kind == "coordinate_change":
            rs.to_phase = r.ref(key + ".to_phase", rd.get("to_phase"), phases, "phase")
            for cname, ex in r.table(key + ".set", rd.get("set")).items():
                if cname not in r.dims:
                    r.fail(f"{key}.set.{cname}", f"unknown coordinate '{cname}'")
                rs.set[cname] = r.expr(f"{key}.set.{cname}", ex, unit=r.dims[cname])
        resets[rname] = rs

    guards = {}
    for gname, gd in r.table("guards", raw.get("guards")).items():
        key = f"guards.{gname}"
        gd = r.table(key, gd)
        ph = r.ref(key + ".phase", gd.get("phase"), phases, "phase")
        direction = gd.get("direction")
        if direction not in (1, -1, 0):
            r.fail(key + ".direction", "direction must be 1 (rising), -1 (falling) or 0 (either)")
        nxt, reset = gd.get("next"), gd.get("reset")
        outcome = r.name(key + ".outcome", gd.get("outcome"))
        r.name(key + ".at_entry", gd.get("at_entry"))
        r.text(key + ".description", gd.get("description"), required=False)
        if outcome is None:
            r.ref(key + ".next", nxt, phases, "phase")
            r.ref(key + ".reset", reset, resets, "reset")
        elif nxt is not None:
            r.fail(key, "a guard has either an 'outcome' or a 'next' phase, not both")
        if "surface" in gd or "point" in gd:
            # the signed distance of a point from a surface (positive on the side its normal points to)
            if "expr" in gd:
                r.fail(key, "give either expr or a point and a surface (its signed distance), not both")
            sf = surfaces[r.ref(key + ".surface", gd.get("surface"), surfaces, "surface")]
            point = gd.get("point")
            if not isinstance(point, list) or len(point) != 2:
                r.fail(key + ".point", "expected a list of two expressions [x, y]")
            pt = [r.expr(f"{key}.point[{j}]", v, unit=_d(LENGTH)) for j, v in enumerate(point)]
            ex = (pt[0] - sf.point[0]) * sf.normal[0] + (pt[1] - sf.point[1]) * sf.normal[1]
        else:
            ex = r.expr(key + ".expr", gd.get("expr"))
            r.dim_of(key + ".expr", ex)
        enabled = gd.get("enabled_when", [])
        if isinstance(enabled, str):
            enabled = [enabled]
        if not isinstance(enabled, list) or not all(isinstance(e, str) for e in enabled):
            r.fail(key + ".enabled_when", "expected an expression or a list of expressions (all must be > 0)")
        if enabled and gd.get("at_entry"):
            r.fail(key + ".enabled_when", "a guard with an enabling condition cannot also have at_entry")
        conds = []
        for j, e in enumerate(enabled):
            ce = r.expr(f"{key}.enabled_when[{j}]", e)
            r.dim_of(f"{key}.enabled_when[{j}]", ce)
            conds.append(ce)
        guards[gname] = Guard(gname, ph, ex, int(direction), nxt, reset, outcome, gd.get("description", ""),
                              gd.get("at_entry"), conds)
        guards[gname].after_bounce = _after_bounce(r, key, gd, raw, phases, resets, contacts)

    sections = {}
    for sname, sd in r.table("sections", raw.get("sections")).items():
        key = f"sections.{sname}"
        sd = r.table(key, sd)
        r.ref(key + ".guard", sd.get("guard"), guards, "guard")
        r.text(key + ".description", sd.get("description"), required=False)
        state = sd.get("state")
        if not isinstance(state, list) or not state or not all(isinstance(s, str) and s in r.dims for s in state):
            r.fail(key + ".state", "expected a list of state names")
        fixed = {n: r.expr(f"{key}.fixed.{n}", e, unit=r.dims.get(n)) for n, e in r.table(key + ".fixed", sd.get("fixed")).items()}
        cv = r.expr(key + ".clock_value", sd["clock_value"], unit=_d(ANGLE)) if "clock_value" in sd else None
        search = {}
        for n, rng in r.table(key + ".search", sd.get("search")).items():
            if n not in state or not isinstance(rng, list) or len(rng) != 2:
                r.fail(f"{key}.search.{n}", "expected [low, high] for a state of the section")
            search[n] = tuple(r.expr(f"{key}.search.{n}", v, allowed={pp.name: pp for pp in params}, unit=r.dims[n])
                              for v in rng)
        sections[sname] = Section(sname, sd["guard"], state, fixed, cv, sd.get("description", ""), search)

    sc = r.table("scales", raw.get("scales"), required=True)
    pdims = {p.name: p.dim for p in params}
    scales = {}
    for sname, want in (("length", LENGTH), ("time", (0, 0, 1)), ("mass", MASS)):
        scales[sname] = r.expr(f"scales.{sname}", sc.get(sname), allowed=pdims, unit=_d(want))

    groups = []
    gnames = set()
    for gname, gd in r.table("groups", raw.get("groups"), required=True).items():
        key = f"groups.{gname}"
        gd = r.table(key, gd)
        ex = r.expr(key + ".expr", gd.get("expr"), allowed=pdims, unit=_d((0, 0, 0)))
        solves = gd.get("solves")
        if solves not in pdims:
            r.fail(key + ".solves", f"'{solves}' is not a parameter")
        if ex.free_symbols and r.symbols[solves] not in ex.free_symbols:
            r.fail(key + ".solves", f"group does not depend on '{solves}'")
        if gname in r.symbols and not (gname == solves and ex == r.symbols[solves]):
            r.fail(key, f"duplicate name '{gname}' (a group may share a name only with the parameter it equals)")
        if gname in gnames:
            r.fail(key, f"duplicate group '{gname}'")
        gnames.add(gname)
        groups.append(Group(gname, ex, solves, gd.get("description", "")))
    solved = [g.solves for g in groups]
    if len(set(solved)) != len(solved):
        r.fail("groups", "two groups solve for the same parameter")
    expected = U.buckingham_count([p.dim for p in params])
    if len(groups) != expected:
        r.fail("groups", f"{len(params)} parameters in 3 base units give {expected} independent groups "
               f"(Buckingham pi), the spec declares {len(groups)}")

    # what pictures of the mechanism show (modelgen.drawing): read last, it may name everything above
    drawing = read_drawing(r, raw.get("drawing"), params=params, coords=coords, clock=clock, prescribed=prescribed,
                           bodies=bodies, contacts=contacts, phases=phases, flips=flips, scales=scales)

    spec = Spec(path=path, sha256=hashlib.sha256(data).hexdigest(), name=name,
                title=model.get("title", name), thesis=model.get("thesis", ""),
                description=model.get("description", ""), parameters=params, coordinates=coords,
                clock=clock, prescribed=prescribed, gravity=gravity, bodies=bodies, springs=springs,
                dampers=dampers, forces=forces, contacts=contacts, phases=phases, guards=guards,
                resets=resets, flips=flips, sections=sections, scales=scales, groups=groups, raw=raw,
                drawing=drawing, surfaces=surfaces)
    # the stick, slip and release modes of contacts with friction (and their transitions), then the
    # guards of other points touching surfaces in every mode
    touches = read_touches(r, raw.get("touches"), spec)
    return expand_touches(expand_massless_slip(expand_friction(spec)), touches)


def _normal(r, key, normal, params):
    """A unit normal [nx, ny]: numbers (normalised here, as floats) or expressions of the
    parameters with one unit (normalised symbolically: (sin(a), cos(a)) stays as written)."""
    if not isinstance(normal, list) or len(normal) != 2:
        r.fail(key, "expected a non-zero vector [nx, ny] of numbers or expressions of the parameters")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in normal):
        n = math.hypot(*normal)
        if n == 0 or not math.isfinite(n):
            r.fail(key, "expected a non-zero finite vector [nx, ny]")
        return (normal[0] / n, normal[1] / n)
    comps = [r.expr(f"{key}[{j}]", v, allowed={pp.name: pp for pp in params}) for j, v in enumerate(normal)]
    dims = [r.dim_of(f"{key}[{j}]", c) for j, c in enumerate(comps)]
    if not (comps[0].is_zero or comps[1].is_zero) and dims[0] != dims[1]:
        r.fail(key, f"the components have different units ({U.format_dim(dims[0])} and {U.format_dim(dims[1])})")
    norm2 = sp.trigsimp(comps[0] ** 2 + comps[1] ** 2)
    at_defaults = {sp.Symbol(pp.name, real=True): pp.default for pp in params}
    value = float(norm2.subs(at_defaults)) if norm2.free_symbols <= set(at_defaults) else float("nan")
    if not (math.isfinite(value) and value > 0):
        r.fail(key, "the normal is zero (or not finite) at the default parameters")
    if norm2 == 1:
        return tuple(comps)
    norm = sp.sqrt(norm2)
    return tuple(c / norm for c in comps)


def _phase_list(r, key, d, phases):
    ph = d.get("phases", list(phases))
    if not isinstance(ph, list):
        r.fail(key + ".phases", "expected a list of phase names")
    for p in ph:
        r.ref(key + ".phases", p, phases, "phase")
    return list(ph)


def _after_bounce(r, key, gd, raw, phases, resets, contacts):
    """A guard's impact in the phase after a bounce (Guard.after_bounce), or None: only an outcome
    guard (the return to a wall that is a failure before any bounce), into a phase whose contact
    the reset's plastic impact hits with restitution."""
    if "after_bounce" not in gd:
        return None
    ab, key = r.table(key + ".after_bounce", gd["after_bounce"]), key + ".after_bounce"
    for k in sorted(set(ab) - {"name", "next", "reset", "description"}):
        r.fail(f"{key}.{k}", "unknown key (expected name, next, reset, description)")
    if gd.get("outcome") is None:
        r.fail(key, "only a guard with an outcome can be an impact after a bounce")
    if r.name(key + ".name", ab.get("name"), optional=False) in raw.get("guards", {}):
        r.fail(key + ".name", f"guard '{ab['name']}' already exists")
    nxt = r.ref(key + ".next", ab.get("next"), phases, "phase")
    rs = resets[r.ref(key + ".reset", ab.get("reset"), resets, "reset")]
    if rs.kind != "plastic_impact" or rs.contact not in phases[nxt].contacts or \
            contacts[rs.contact].restitution is None:
        r.fail(key + ".reset", f"expected a plastic_impact of a contact of phase {nxt} with a restitution")
    return {"name": ab["name"], "next": nxt, "reset": ab["reset"],
            "description": r.text(key + ".description", ab.get("description"), required=False)}
